"""The Powerball kernel (:func:`powerball_pin.ik.nominal_equations.pose_branches`) compiled, and the
batch built on it.

Compiled by :func:`powerball_pin.compiled.kernel` (Numba ``njit``, ``nopython``, no ``fastmath``:
IEEE arithmetic in source order, cached on disk) when Numba is installed, else the interpreted
function itself; ``pose_branches.py_func`` is the interpreted original either way. Importing this
module imports Numba (about 0.4 s, and about 0.5-0.7 s more for the first call of a process, which
loads the cached machine code): :mod:`powerball_pin.ik.kernel_choice` imports it only when forced
(:func:`powerball_pin.ik.kernel_choice.use_compiled_kernel`) or for a very large batch, so neither a
one-shot ``powerball ik`` nor a running loop of single poses pays it.

:func:`batch_branches` solves N poses in blocks of :data:`BLOCK`: one compiled call computes the
arguments of the 19 ``atan2`` of every pose of the block (pass 1 of the kernel, ``phase`` 3: the
kernel loops over the poses itself; a compiled call per pose cost as much as the pass), NumPy's
``arctan2`` evaluates them in one vectorised call (SIMD: about 1.8 ns each here against 21 ns for
the C library's scalar ``atan2``), a second compiled call assembles the branches (pass 2) and
writes the result's masks. Its angles equal the single-pose kernel's to the last bits of the two
``atan2`` implementations (measured: at most 4.4e-16 rad apart); the flags are the same.
Measured on 100,000 poses (load 1.7-3.0): 0.23-0.24 us/pose, 0.53x the NumPy batch; the passes
take 0.14 us/pose on warm memory, the rest is the first touch of the fresh 38 MB result.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..compiled import kernel
from .analytic import NEAR, REACHABLE, SINGULAR_MASK, UNREACHABLE, WITHIN
from .nominal_equations import atan2_slots
from .nominal_equations import pose_branches as _equations

BatchBranches = tuple[int, NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_],
                      NDArray[np.bool_], NDArray[np.int64]]
"""What :func:`batch_branches` returns: (bad, q, valid, singular, within, near)."""

pose_branches = kernel(_equations)
"""Compiled :func:`powerball_pin.ik.nominal_equations.pose_branches` (same arguments, results)."""

BLOCK = 2048
"""Poses per block of :func:`batch_branches` (its 38 x 2048 scratch floats, 44 x 2048 with a
shoulder or lateral offset, stay in cache)."""
_PAD = 8
"""Scratch rows are BLOCK + 8 floats apart: rows a multiple of 4 KiB apart map to one L1 cache set
(the 38 rows pass 1 writes per pose would evict each other)."""


@kernel
def _arguments(c: NDArray[np.float64], poses: NDArray[np.float64], previous: NDArray[np.float64],
               has_previous: bool, seeding: bool, q: NDArray[np.float64],
               flags: NDArray[np.int64], scratch: NDArray[np.float64], stride: int) -> int:
    """Pass 1 for every pose of a block; -1, or the index of the first pose refused."""
    status = pose_branches(c, poses, 0, previous, has_previous, seeding, True, q, flags, scratch,
                           stride, 3)
    return -1 if status == REACHABLE else status // 4


@kernel
def _assemble(c: NDArray[np.float64], poses: NDArray[np.float64], previous: NDArray[np.float64],
              has_previous: bool, seeding: bool, q: NDArray[np.float64],
              flags: NDArray[np.int64], scratch: NDArray[np.float64], stride: int,
              valid: NDArray[np.bool_], singular: NDArray[np.bool_], within: NDArray[np.bool_],
              near: NDArray[np.int64]) -> int:
    """Pass 2 for every pose of a block, and its masks; the number of branches put in ``near``.

    An unreachable pose gets zeros and no valid branch. ``valid``, ``singular``, ``within`` (8 m,)
    are the block's slices of the result's masks; ``near`` (8 m,) receives the block's flat branch
    indices that are just outside a limit (the NEAR bit, for the conditioning-aware recheck).
    """
    pose_branches(c, poses, 0, previous, has_previous, seeding, True, q, flags, scratch, stride, 4)
    found = 0
    for k in range(len(flags)):  # no branch: a SIMD loop
        bits = flags[k]
        valid[k] = (bits & UNREACHABLE) == 0
        singular[k] = (bits & SINGULAR_MASK) != 0
        within[k] = (bits & WITHIN) != 0
        found |= bits & NEAR
    count = 0
    if found:  # rare
        for k in range(len(flags)):
            if flags[k] & NEAR:
                near[count] = k
                count += 1
    return count


def batch_branches(c: NDArray[np.float64], poses: NDArray[np.float64],
                   previous: NDArray[np.float64] | None, seeding: bool) -> BatchBranches:
    """Every branch of N poses, coinciding branches kept (all valid), block by block.

    Per block of :data:`BLOCK` poses: pass 1 (the 19 or 22 ``atan2`` arguments of every pose), one
    vectorised ``numpy.arctan2`` over the block's contiguous arguments, pass 2 (angles, flags and
    the masks written straight into the result).

    Args:
        c: constants (:func:`powerball_pin.ik.nominal_equations.constants_array`).
        poses: (N, 4, 4) C-contiguous flange poses in the base frame (metres).
        previous: (N, 6) or (6,) joint angles (rad) fixing the free angles at singularities.
        seeding: as in :func:`powerball_pin.ik.nominal_equations.pose_branches`.

    Returns:
        ``(bad, q, valid, singular, within, near)``: -1 or the index of the first pose that is not
        a finite rigid transform (or whose previous configuration is not finite; then the rest is
        incomplete); q (N, 8, 6) joint angles (rad, 0 for an unreachable pose); the (N, 8) masks
        valid, singular, within (the limits widened by LIMIT_TOLERANCE); near, the flat indices
        into the N * 8 branches just outside a limit (within MAX_ROUNDOFF_TOLERANCE), ascending.
    """
    count = poses.shape[0]
    entries = poses.reshape(16 * count)
    q = np.empty(48 * count)
    valid = np.empty(8 * count, dtype=np.bool_)
    singular = np.empty(8 * count, dtype=np.bool_)
    within = np.empty(8 * count, dtype=np.bool_)
    size = min(count, BLOCK)
    flags = np.empty(8 * size, dtype=np.int64)  # per block: the state between the passes
    near_block = np.empty(8 * size, dtype=np.int64)
    near: list[NDArray[np.int64]] = []
    has_previous = previous is not None
    rows = np.zeros(6) if previous is None else np.ascontiguousarray(previous, dtype=float)
    shared = rows.size == 6
    stride = size + _PAD
    slots = atan2_slots(c)
    work = np.zeros(2 * slots * stride)
    arguments_y, arguments_x = work[:slots * stride], work[slots * stride:]
    shape = (count, 8, 6), (count, 8)
    for start in range(0, count, BLOCK):
        stop = min(count, start + BLOCK)
        block = entries[16 * start:16 * stop]
        reference = rows.reshape(-1) if shared else rows[start:stop].reshape(-1)
        out, bits = q[48 * start:48 * stop], flags[:8 * (stop - start)]
        bad = _arguments(c, block, reference, has_previous, seeding, out, bits, work, stride)
        if bad >= 0:
            empty = np.empty(0, dtype=np.int64)
            return (start + bad, q.reshape(shape[0]), valid.reshape(shape[1]),
                    singular.reshape(shape[1]), within.reshape(shape[1]), empty)
        np.arctan2(arguments_y, arguments_x, out=arguments_y)  # in place, contiguous: SIMD
        found = _assemble(c, block, reference, has_previous, seeding, out, bits, work, stride,
                          valid[8 * start:8 * stop], singular[8 * start:8 * stop],
                          within[8 * start:8 * stop], near_block)
        if found:
            near.append(near_block[:found] + 8 * start)
    recheck = np.concatenate(near) if near else np.empty(0, dtype=np.int64)
    return (-1, q.reshape(shape[0]), valid.reshape(shape[1]), singular.reshape(shape[1]),
            within.reshape(shape[1]), recheck)
