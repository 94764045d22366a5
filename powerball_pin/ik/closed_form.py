"""Closed-form IK of the two closed-form geometry classes, all eight branches, of one pose or N
poses.

Written on the product-of-exponentials chain of :mod:`powerball_pin.ik.chain`
with the subproblems of :mod:`powerball_pin.ik.subproblems` (the method of
IK-Geo, Elias and Wen 2022, in our own code). Poses are flange poses in
the base frame; ``R_06 = R R_6T^T``. The equations below are implemented once,
for one pose, in the kernel :mod:`powerball_pin.ik.closed_form_equations`
(compiled by :mod:`powerball_pin.ik.closed_form_kernel` when Numba is there);
this module chooses the form (the policy of :mod:`powerball_pin.ik.kernel_choice`:
single poses and batches below :data:`COMPILE_BATCH` interpreted, unless a compiled
batch has already run in the process or the compiled kernel is forced) and turns the
kernel's flags into :class:`ClosedFormBranches` (N poses) or :class:`ScalarBranch`
lists (one pose).

OPW family (spherical wrist at ``W``, axes 2 and 3 parallel)::

    x = p - R_06 p_6T - p_01                      (wrist centre from joint 1's point)
    q1:  x . rot(h1, q1) h2 = h2 . (p_12 + p_23 + p_34)        subproblem 4 -> shoulder bit
    q3:  |p_23 + rot(h3, q3) p_34| = |rot(h1, -q1) x - p_12|   subproblem 3 -> elbow bit
    q2:  rot(h2, q2) (p_23 + rot(h3, q3) p_34) = rot(h1, -q1) x - p_12   subproblem 1
    q5:  h4 . rot(h5, q5) h6 = h4 . R_03^T R_06 h6             subproblem 4 -> wrist bit
    q4:  rot(h4, q4) rot(h5, q5) h6 = R_03^T R_06 h6           subproblem 1
    q6:  rot(h6, q6) = (R_03 R_4 R_5)^T R_06                   subproblem 1

(the first holds because rotations about h2 = +-h3 keep the h2 component). On the Powerball these
are the thesis's steps (section 4.2): ``x`` is the wrist centre of eq. 4.4-4.5; the subproblems for
q1 and q2 are eq. 4.7 (Paden-Kahan subproblem 2 about axes 1 and 2, split into 4 and 1); the one
for q3 is the law of cosines of eq. 4.6; those for q5, q4, q6 the roll-pitch-roll wrist of eq.
4.8-4.9. The branch labels differ only in which root is called ``+``: this kernel's branch ``j``
is Table 4.3's ``j XOR 5`` (shoulder and elbow bits flipped; tested on 10,000 poses), and its
angles agree with the thesis kernel's (:mod:`powerball_pin.ik.nominal_equations`) to about 1e-9
rad, not bitwise (docs/ik.md, "Issue 31", for the speed and accuracy of both).
UR family (axes 2, 3, 4 parallel with signs ``s3 = h2 . h3``, ``s4 = h2 . h4``;
axes 5 and 6 meet, p_56 = 0)::

    e = p - R_06 p_6T - p_01
    q1:  e . rot(h1, q1) h2 = h2 . (p_12 + p_23 + p_34 + p_45)  subproblem 4 -> shoulder bit
    q5:  h2 . rot(h5, q5) h6 = h2 . R_1^T R_06 h6               subproblem 4 -> wrist bit
    q6:  rot(h6, -q6) rot(h5, -q5) h2 = R_06^T R_1 h2           subproblem 1
    phi = q2 + s3 q3 + s4 q4 from R_24 = R_1^T R_06 R_6^T R_5^T  subproblem 1
    q3:  |p_23 + rot(h3, q3) p_34| = |R_1^T e - p_12 - R_24 p_45|  subproblem 3 -> elbow bit
    q2:  subproblem 1 as above;  q4 = s4 (phi - q2 - s3 q3)

Branch bits: 1 for the ``+`` root of the subproblem (``atan2(B, A) + arccos``),
0 for the ``-`` root; the topology code is ``"wes"`` (wrist, elbow, shoulder),
branches ordered as :data:`~powerball_pin.ik.topology.TOPOLOGIES`. A double
root (the two roots meet: stretched or folded elbow, wrist centre on a
shoulder boundary, aligned wrist axes) marks the branches singular and the
``-`` branch a duplicate of the ``+`` one; an angle the pose does not fix
(wrist centre on axis 1, axes 4 and 6 aligned) is taken from ``previous``, else 0. ``seeding``
(refinement of a calibrated model) keeps every root at least SEED_ELBOW_MARGIN from a double root
and the angles of branches without a root.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ..compiled import numba_available
from .chain import Chain
from .closed_form_equations import (
    DOUBLES_MASK,
    DUPLICATE_MASK,
    DUPLICATE_SHIFT,
    FAILED_MASK,
    FAILED_SHIFT,
    ROUGH,
    STAGE_ORDERS,
    batch_branches,
    constants_array,
    pose_branches,
)
from .kernel_choice import forced_choice  # the forced choice, shared

COMPILE_BATCH = 10_000
"""A batch of at least this many poses loads the compiled kernel (interpreted, a pose costs 80-120
us; loading the compiled kernel 0.5-1 s, after which a pose costs about 2 us)."""

_NO_PREVIOUS = np.zeros(6)
_NO_PREVIOUS_LIST = [0.0] * 6
_new = tuple.__new__
_batch_warm = [False]


class ClosedFormBranches(NamedTuple):
    """All eight branches of N poses, branch axis in TOPOLOGIES order.

    ``q`` (N, 8, 6) in [-pi, pi] (0 where not valid unless seeding); ``valid`` (N, 8); ``singular``
    (N, 8); ``duplicate_of`` (N, 8): -1, or the branch index this (singular) branch coincides with
    (a double root); ``failed`` (N, 8): "" or the joint whose subproblem has no root on this
    branch (``"q1"``, ``"q3"``, ``"q5"``); ``rough`` (N, 8): an arccos near a double root lost
    digits (the branch wants Newton steps).
    """

    q: NDArray[np.float64]
    valid: NDArray[np.bool_]
    singular: NDArray[np.bool_]
    duplicate_of: NDArray[np.intp]
    failed: NDArray[np.str_]
    rough: NDArray[np.bool_]


class ScalarBranch(NamedTuple):
    """One branch: ``q`` (6 angles in [-pi, pi], or None if ``failed``), ``singular``,
    ``duplicate_of`` (-1 or a branch index), ``failed`` ("" or the joint without a root),
    ``rough`` (to polish), ``singularity`` (which subproblems are at a double root, e.g. "elbow
    (q3 double root)")."""

    q: tuple[float, ...] | None
    singular: bool
    duplicate_of: int
    failed: str
    rough: bool
    singularity: str = ""


class ClosedFormConstants(NamedTuple):
    """The kernel constants of one chain: the array (compiled kernel), the list (interpreted),
    the class, and per flag value the failed joint and the singularity words."""

    array: NDArray[np.float64]
    values: list[float]
    geometry_class: str
    joints: tuple[str, ...]


_STAGE_WORDS = {"s": "shoulder (q1", "e": "elbow (q3", "w": "wrist (q5"}
_STAGE_JOINTS = {"s": "q1", "e": "q3", "w": "q5"}


@lru_cache(maxsize=32)
def _cached(h: bytes, p: bytes, rotation: bytes, geometry_class: str) -> ClosedFormConstants:
    array = constants_array(np.frombuffer(h).reshape(6, 3), np.frombuffer(p).reshape(7, 3),
                            np.frombuffer(rotation).reshape(3, 3), geometry_class)
    joints = ("", *(_STAGE_JOINTS[stage] for stage in STAGE_ORDERS[geometry_class]))
    return ClosedFormConstants(array, array.tolist(), geometry_class, joints)


def scalar_chain(chain: Chain, geometry_class: str | None = None) -> ClosedFormConstants:
    """The closed-form kernel's constants of ``chain`` (cached per chain values).

    Args:
        chain: the product-of-exponentials chain of an exact OPW or UR-family model.
        geometry_class: "opw" or "three_parallel"; None: the UR family when axes 2, 3 and 4 are
            parallel, else the OPW family.

    Returns:
        The constants (:class:`ClosedFormConstants`).
    """
    h, p, r = (np.ascontiguousarray(x, dtype=float) for x in (chain.h, chain.p,
                                                                chain.rotation_tool))
    if geometry_class is None:
        parallel = abs(abs(float(h[1] @ h[3])) - 1.0) < 1e-9 and abs(abs(float(h[1] @ h[2]))
                                                                       - 1.0) < 1e-9
        geometry_class = "three_parallel" if parallel else "opw"
    return _cached(h.tobytes(), p.tobytes(), r.tobytes(), geometry_class)


def _compiled_single() -> bool:
    """Whether this single pose runs the compiled kernel: only when
    :func:`~powerball_pin.ik.kernel_choice.use_compiled_kernel` forces it (a running process never
    switches on its own, :mod:`powerball_pin.ik.kernel_choice`)."""
    return bool(forced_choice()) and numba_available()


@lru_cache(maxsize=1)
def _compiled_kernel() -> Any:
    """The compiled single-pose kernel (imports Numba, once)."""
    from .closed_form_kernel import pose_branches as compiled

    return compiled


def _compiled_batch(count: int) -> bool:
    """Whether a batch of ``count`` poses runs the compiled kernel (as forced, else for at least
    COMPILE_BATCH poses or once a compiled batch has run: no stall in a running process)."""
    forced = forced_choice()
    if forced is not None:
        return bool(forced) and numba_available()
    if _batch_warm[0] or (count >= COMPILE_BATCH and numba_available()):
        _batch_warm[0] = True
        return True
    return False


def solve_pose(constants: ClosedFormConstants, rows: Any, previous: Any = None,
               seeding: bool = False) -> list[ScalarBranch]:
    """The eight branches of one flange pose (base frame), in TOPOLOGIES order.

    Args:
        constants: :func:`scalar_chain` of the chain.
        rows: the 3 x 4 or 4 x 4 rows of the rigid flange pose (metres), already checked.
        previous: 6 joint angles (rad) fixing the free angles at singularities, or None (0).
        seeding: seeds for a calibrated model's refinement (every root kept SEED_ELBOW_MARGIN
            from a double root, none reported as failed).

    Returns:
        Eight :class:`ScalarBranch`.
    """
    has_previous = previous is not None
    if _compiled_single():
        compiled_kernel = _compiled_kernel()
        if len(rows) == 4:
            pose = np.array(rows, dtype=float).reshape(16)
        else:
            pose = np.zeros(16)
            pose[:12] = np.asarray(rows, dtype=float)[:3, :4].reshape(12)
        q_array, flags_array = np.empty(48), np.empty(8, dtype=np.int64)
        compiled_kernel(constants.array, pose, 0, np.asarray(previous, dtype=float)
                        if has_previous else _NO_PREVIOUS, has_previous, seeding, q_array,
                        flags_array)
        q, flags = q_array.tolist(), flags_array.tolist()
    else:
        q, flags = [0.0] * 48, [0] * 8
        pose_branches(constants.values, [float(x) for row in rows for x in row[:4]], 0,
                      [float(x) for x in previous] if has_previous else _NO_PREVIOUS_LIST,
                      has_previous, seeding, q, flags)
    if not any(flags):  # the common case: eight regular branches (tuple.__new__: 10x faster)
        return [_new(ScalarBranch, (tuple(q[6 * k:6 * k + 6]), False, -1, "", False, ""))
                for k in range(8)]
    order = STAGE_ORDERS[constants.geometry_class]
    branches = []
    for k, bits in enumerate(flags):
        failed = constants.joints[(bits & FAILED_MASK) >> FAILED_SHIFT]
        doubles = bits & DOUBLES_MASK
        singular = doubles != 0 and not failed
        words = ", ".join(f"{_STAGE_WORDS[order[level]]} double root)" for level in range(3)
                          if doubles >> level & 1) if singular else ""
        branches.append(ScalarBranch(None if failed else tuple(q[6 * k:6 * k + 6]), singular,
                                     ((bits & DUPLICATE_MASK) >> DUPLICATE_SHIFT) - 1, failed,
                                     bool(bits & ROUGH), words))
    return branches


def _interpreted_batch(c: list[float], poses: NDArray[np.float64],
                       previous: NDArray[np.float64] | None, seeding: bool
                       ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The interpreted kernel over N poses (on lists of Python floats: its fastest form)."""
    count = poses.shape[0]
    rows = [0.0] * 6 if previous is None else np.ascontiguousarray(previous, dtype=float
                                                                    ).reshape(-1).tolist()
    q, flags = [0.0] * (48 * count), [0] * (8 * count)
    batch_branches(c, poses.reshape(16 * count).tolist(), rows, previous is not None, seeding, q,
                   flags)
    return np.array(q).reshape(count, 8, 6), np.array(flags, dtype=np.int64).reshape(count, 8)


def solve_poses(chain: Chain, poses: NDArray[np.float64], geometry_class: str,
                previous: NDArray[np.float64] | None = None, seeding: bool = False,
                compiled: bool | None = None) -> ClosedFormBranches:
    """The eight branches of N flange poses (base frame) of an OPW or UR-family chain.

    Args:
        chain: the product-of-exponentials chain.
        poses: (N, 4, 4) rigid flange poses in the base frame (metres), already checked.
        geometry_class: "opw" or "three_parallel".
        previous: (N, 6) or (6,) joint angles (rad) fixing the free angles, or None (0).
        seeding: as in :func:`solve_pose`; the angles of branches without a root are kept.
        compiled: True runs the compiled kernel (when Numba is there: a caller that has loaded
            Numba anyway), None the policy of the module.

    Returns:
        The :class:`ClosedFormBranches`.
    """
    constants = scalar_chain(chain, geometry_class)
    poses = np.ascontiguousarray(poses, dtype=float)
    if (numba_available() if compiled else _compiled_batch(poses.shape[0])):
        from .closed_form_kernel import batch_branches

        q, flags = batch_branches(constants.array, poses, previous, seeding)
    else:
        q, flags = _interpreted_batch(constants.values, poses, previous, seeding)
    failed_code = (flags & FAILED_MASK) >> FAILED_SHIFT
    valid = failed_code == 0
    if not seeding:
        q[~valid] = 0.0
    failed = np.array(constants.joints)[failed_code]
    singular = ((flags & DOUBLES_MASK) != 0) & valid
    duplicate = ((flags & DUPLICATE_MASK) >> DUPLICATE_SHIFT) - 1
    return ClosedFormBranches(q, valid, singular, duplicate.astype(np.intp), failed,
                              (flags & ROUGH) != 0)


def solve_opw(chain: Chain, poses: NDArray[np.float64], previous: NDArray[np.float64] | None = None,
              seeding: bool = False) -> ClosedFormBranches:
    """Eight branches of the OPW family for flange poses (N, 4, 4) in the base frame (see the
    module).

    Args:
        chain: the chain of an OPW-family model.
        poses: (N, 4, 4) rigid flange poses (metres).
        previous: (N, 6) or (6,) joint angles (rad) fixing the free angles, or None.
        seeding: as in :func:`solve_pose`.

    Returns:
        The :class:`ClosedFormBranches`.
    """
    return solve_poses(chain, poses, "opw", previous, seeding)


def solve_three_parallel(chain: Chain, poses: NDArray[np.float64],
                         previous: NDArray[np.float64] | None = None, seeding: bool = False
                         ) -> ClosedFormBranches:
    """Eight branches of the UR family for flange poses (N, 4, 4) in the base frame (see the
    module).

    Args:
        chain: the chain of a UR-family model.
        poses: (N, 4, 4) rigid flange poses (metres).
        previous: (N, 6) or (6,) joint angles (rad) fixing the free angles, or None.
        seeding: as in :func:`solve_pose`.

    Returns:
        The :class:`ClosedFormBranches`.
    """
    return solve_poses(chain, poses, "three_parallel", previous, seeding)


SOLVERS = {"opw": solve_opw, "three_parallel": solve_three_parallel}
"""The closed form (N poses) of each closed-form geometry class."""

SCALAR_SOLVERS = {"opw": solve_pose, "three_parallel": solve_pose}
"""The closed form of one pose of each class (the class is in the constants)."""

FAILURE_REASONS = {
    ("opw", "q1"): "the wrist centre is too close to axis 1 for the shoulder offset",
    ("opw", "q3"): "the wrist centre is out of the elbow's reach on this shoulder branch",
    ("opw", "q5"): "the wrist cannot turn the flange axis onto the target",
    (
        "three_parallel",
        "q1",
    ): "the flange-offset point is too close to axis 1 for the shoulder offset",
    ("three_parallel", "q5"): "the flange axis cannot be reached with this shoulder branch",
    ("three_parallel", "q3"): "the wrist is out of the elbow's reach on this branch",
}
"""Why a branch has no root, by class and the joint whose subproblem failed."""
