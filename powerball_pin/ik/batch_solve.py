"""Batch IK: every branch for N poses of one model, vectorised per solver path.

The Powerball kernel's path is the vectorised NumPy form of thesis eq. 4.4-4.9
(:mod:`powerball_pin.ik.batch`, poses checked block by block as they are copied);
the subproblem closed forms are vectorised over the poses
(:mod:`powerball_pin.ik.closed_form`), polished by Newton steps where round-off
left more than 1e-13; the refined path converges the eight seeds of every pose
in one damped Newton (:func:`powerball_pin.ik.refine.refine`); a general 6R arm
is searched pose by pose. Then the angles are wrapped into the joint ranges and
the limits checked (with the conditioning-aware round-off tolerance just outside
a limit).
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import IKError
from ..model.robot_model import FLANGE_FRAME
from .batch import analytic_poses
from .elimination import MAX_SOLUTIONS
from .fallback import Extras, no_extras
from .kernel_choice import compiled_batch
from .limits import (
    LIMIT_TOLERANCE,
    MAX_ROUNDOFF_TOLERANCE,
    within_limits_with_roundoff,
    wrap_angles,
)
from .poses import BlockCheck, check_poses, pose_array
from .refine import SINGULAR_VALUE_TOLERANCE, Refinement, refine
from .result import BatchIKResult


class _SolverParts(Protocol):
    """What the batch reads of :class:`powerball_pin.ik.solver.IKSolver` (typed structurally, so
    this module does not import the solver that imports it)."""

    model: Any
    method: str
    assembly: Any
    kinematics: Any
    constants: Any
    kernel_array: NDArray[np.float64] | None
    base_inverse: NDArray[np.float64] | None
    uses_kernel: bool
    topologies: Any
    fallback: Any

    def tool_inverse(self, frame: str) -> NDArray[np.float64] | None: ...

    def flange_in_base(self, poses: NDArray[np.float64], frame: str) -> NDArray[np.float64]: ...

    def closed_form_branches(self, flange: NDArray[np.float64],
                             previous: NDArray[np.float64] | None) -> Any: ...

    def refined_seeds(self, flange: NDArray[np.float64],
                      previous: NDArray[np.float64] | None) -> NDArray[np.float64]: ...

    def general_ik(self) -> Any: ...


REFINED_TOLERANCE = 1e-12
"""The refined path converges every branch to this (m, rad)."""

REFINED_SLOTS = 16
"""Slots per pose of a refined batch: the eight branches (Table 4.3), then up to eight extra
solutions the fallback found (a calibrated arm near a singularity of its ideal arm has more than
eight; docs/ik.md, "Result shapes (the slot rule)")."""

DUPLICATE_TOLERANCE = 1e-7
"""Refined branches closer than this (rad, every joint) have merged into one configuration."""


def solve_poses(solver: _SolverParts, transforms_frame_to_world: ArrayLike,
                frame: str = FLANGE_FRAME, previous: ArrayLike | None = None) -> BatchIKResult:
    """Every branch for N poses (N, 4, 4) of ``frame`` in the world (what
    :meth:`powerball_pin.ik.solver.IKSolver.solve_batch` runs).

    Args:
        solver: the model's solver (its path, kernel constants, chains, refiner).
        transforms_frame_to_world: (N, 4, 4) target poses (rigid, metres).
        frame: ``"dh_flange"`` or a fixed frame of the model.
        previous: (6,) or (N, 6) joint angles (rad): free angles at singularities and the 2 pi
            equivalents of joints with ranges wider than [-pi, pi].

    Returns:
        The :class:`BatchIKResult`.

    Raises:
        IKError: a bad pose (named by index) or previous configuration.
    """
    poses = pose_array(transforms_frame_to_world)
    n = poses.shape[0]
    reference = None
    if previous is not None:
        reference = np.asarray(previous, dtype=float)
        if reference.shape not in ((6,), (n, 6)) or not np.all(np.isfinite(reference)):
            raise IKError(
                f"previous must be 6 finite joint angles or an (N, 6) array, got shape "
                f"{reference.shape}"
            )
    tool = solver.tool_inverse(frame)
    fast = solver.uses_kernel and solver.method == "analytic"
    if tool is None and solver.base_inverse is None and fast:
        # the kernel checks each block of poses as it copies it (the full check names a bad
        # pose)
        flange, check = poses, BlockCheck(poses)
    else:
        flange, check = solver.flange_in_base(check_poses(poses), frame), None
    limits = (np.array(solver.assembly.lower), np.array(solver.assembly.upper))
    broadcast = None if reference is None else np.broadcast_to(reference, (n, 6))
    recheck = None
    # joint ranges inside [-pi, pi]: the principal angles from the kernel are the only
    # candidates
    fast_limits = fast and not solver.assembly.wide_joints
    compiled = fast and compiled_batch(n)
    within: NDArray[np.bool_] | None = None
    if compiled:  # one compiled pass per block (its own pose check; check_poses names a bad one)
        from .nominal_kernel import batch_branches

        assert solver.kernel_array is not None
        bad, q, valid, singular, within, recheck = batch_branches(
            solver.kernel_array, np.ascontiguousarray(flange), reference, False)
        if bad >= 0:
            check_poses(poses)  # raises; a pose it accepts (last row within 1e-9) takes NumPy
            compiled = False
    if compiled:
        pass  # solved above
    elif fast:
        assert solver.constants is not None
        q, valid, singular, within, recheck = analytic_poses(
            solver.constants, flange, reference, False, limits if fast_limits else None, check)
    elif solver.method == "analytic":
        branches = solver.closed_form_branches(flange, broadcast)
        q, valid, singular = branches.q, branches.valid, branches.singular
    elif solver.method == "refined":
        seeds = solver.refined_seeds(flange, broadcast)
        result = refine(solver.kinematics, flange, seeds.reshape(-1, 6), REFINED_TOLERANCE,
                        REFINED_TOLERANCE, merge_tolerance=DUPLICATE_TOLERANCE)
        # None: switched off by the caller; the extra solutions go to slots 8-15
        extras = (no_extras() if solver.fallback is None
                  else solver.fallback.repair(flange, seeds, result.values, result.counts).extras)
        # the refiner's angles in [-pi, pi] are the only candidates
        if not solver.assembly.wide_joints:
            q, valid, within, singular, recheck = _refined_masks(solver, result, n, extras)
            fast_limits = True
        else:
            values = np.zeros((n, REFINED_SLOTS, 9))
            counts = np.zeros((n, REFINED_SLOTS, 3), dtype=np.intp)
            values[:, :8], counts[:, :8] = result.values.reshape(n, 8, 9), result.counts.reshape(
                n, 8, 3)
            values[extras.poses, 8 + extras.slots] = extras.values
            counts[extras.poses, 8 + extras.slots] = extras.counts
            q = values[:, :, :6]
            # a branch whose seed converged to an earlier branch's configuration merged into it
            valid = (counts[:, :, 1] == 1) & (counts[:, :, 2] < 0)
            singular = (values[:, :, 8] < SINGULAR_VALUE_TOLERANCE) & valid
    else:
        q = np.zeros((n, MAX_SOLUTIONS, 6))
        valid = np.zeros((n, MAX_SOLUTIONS), dtype=bool)
        for i, (found, _, _) in enumerate(solver.general_ik().solve_many(flange)):
            q[i, :len(found)], valid[i, :len(found)] = found, True
        singular = np.zeros_like(valid)
    if not fast_limits:
        q, within, recheck = _wrapped_within_limits(solver, q, valid, limits, broadcast)
    # just outside a limit (rare): near a singularity round-off exceeds LIMIT_TOLERANCE
    assert within is not None and recheck is not None
    if recheck.size:
        within.reshape(-1)[recheck] = within_limits_with_roundoff(
            solver.model, q.reshape(-1, 6)[recheck]
        )
    return BatchIKResult(q, valid, within, singular, solver.topologies, solver.method)


def _wrapped_within_limits(
    solver: _SolverParts, q: NDArray[np.float64], valid: NDArray[np.bool_],
    limits: tuple[NDArray[np.float64], NDArray[np.float64]],
    broadcast: NDArray[np.float64] | None,
) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.intp]]:
    """Angles (rad) wrapped into the limits (the 2 pi equivalent nearest ``broadcast``), zero on
    invalid branches; the within-limits mask; the flat indices just outside a limit by no more
    than round-off (to be re-checked)."""
    q = wrap_angles(q, limits[0], limits[1], 0.0 if broadcast is None else broadcast[:, None, :])
    q[~valid] = 0.0
    within = valid & solver.model.within_limits(q, LIMIT_TOLERANCE)
    outside = np.flatnonzero(valid & ~within)
    q_outside = q.reshape(-1, 6)[outside]
    excess = np.maximum(limits[0] - q_outside, q_outside - limits[1]).max(axis=-1, initial=-np.inf)
    return q, within, outside[excess <= MAX_ROUNDOFF_TOLERANCE]


def _refined_masks(solver: _SolverParts, result: Refinement, n: int, extras: Extras) -> tuple[
        NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_],
        NDArray[np.intp]]:
    """q (N, 16, 6), valid, within, singular (N, 16) and the flat indices to recheck with the
    round-off tolerance, in one compiled pass over the eight branches
    (:func:`powerball_pin.ik.refined_kernels.batch_masks`; joint ranges inside [-pi, pi]) and one
    over the extra solutions, written to slots 8-15."""
    from .refined_kernels import batch_masks

    lower, upper = np.array(solver.assembly.lower), np.array(solver.assembly.upper)
    limits = np.ascontiguousarray(
        np.stack([lower - LIMIT_TOLERANCE, upper + LIMIT_TOLERANCE, lower, upper]))
    m = REFINED_SLOTS * n
    q = np.empty((m, 6))
    valid, within, singular, near = (np.empty(m, dtype=bool) for _ in range(4))
    batch_masks(result.values, result.counts, limits, MAX_ROUNDOFF_TOLERANCE,
                SINGULAR_VALUE_TOLERANCE, q, valid, within, singular, near, REFINED_SLOTS)
    if extras.poses.size:
        k = extras.poses.size
        extra_q = np.empty((k, 6))
        flags = tuple(np.empty(k, dtype=bool) for _ in range(4))
        extra_valid, extra_within, extra_singular, extra_near = flags
        batch_masks(np.ascontiguousarray(extras.values), np.ascontiguousarray(extras.counts),
                    limits, MAX_ROUNDOFF_TOLERANCE, SINGULAR_VALUE_TOLERANCE, extra_q, extra_valid,
                    extra_within, extra_singular, extra_near, 8)
        rows = REFINED_SLOTS * extras.poses + 8 + extras.slots
        q[rows] = extra_q
        for out, flag in zip((valid, within, singular, near), flags, strict=True):
            out[rows] = flag
    return (q.reshape(n, REFINED_SLOTS, 6), valid.reshape(n, REFINED_SLOTS),
            within.reshape(n, REFINED_SLOTS), singular.reshape(n, REFINED_SLOTS),
            np.flatnonzero(near))
