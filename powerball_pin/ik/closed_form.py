"""Closed-form IK of the two closed-form geometry classes, all eight branches, vectorised over N
poses.

Written on the product-of-exponentials chain of :mod:`powerball_pin.ik.chain`
with the subproblems of :mod:`powerball_pin.ik.subproblems` (the method of
IK-Geo, Elias and Wen 2022, in our own NumPy code). Poses are flange poses in
the base frame; ``R_06 = R R_6T^T``.

OPW family (spherical wrist at ``W``, axes 2 and 3 parallel)::

    x = p - R_06 p_6T - p_01                      (wrist centre from joint 1's point)
    q1:  x . rot(h1, q1) h2 = h2 . (p_12 + p_23 + p_34)        subproblem 4 -> shoulder bit
    q3:  |p_23 + rot(h3, q3) p_34| = |rot(h1, -q1) x - p_12|   subproblem 3 -> elbow bit
    q2:  rot(h2, q2) (p_23 + rot(h3, q3) p_34) = rot(h1, -q1) x - p_12   subproblem 1
    q5:  h4 . rot(h5, q5) h6 = h4 . R_03^T R_06 h6             subproblem 4 -> wrist bit
    q4:  rot(h4, q4) rot(h5, q5) h6 = R_03^T R_06 h6           subproblem 1
    q6:  rot(h6, q6) = (R_03 R_4 R_5)^T R_06                   subproblem 1

(the first holds because rotations about h2 = +-h3 keep the h2 component).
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

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from .analytic import SEED_ELBOW_MARGIN
from .chain import Chain, rotations
from .subproblems import perpendicular, rotate, subproblem1, subproblem3, subproblem4
from .topology import TOPOLOGIES


class ClosedFormBranches(NamedTuple):
    """All eight branches of N poses, branch axis in TOPOLOGIES order.

    ``q`` (N, 8, 6) in [-pi, pi] (0 where not valid); ``valid`` (N, 8); ``singular`` (N, 8);
    ``duplicate_of`` (N, 8): -1, or the branch index this branch coincides with (a double root);
    ``failed`` (N, 8): "" or the joint whose subproblem has no root on this branch (``"q1"``,
        ``"q3"``, ``"q5"``).
    """

    q: NDArray[np.float64]
    valid: NDArray[np.bool_]
    singular: NDArray[np.bool_]
    duplicate_of: NDArray[np.intp]
    failed: NDArray[np.str_]


def _permutation(order: tuple[str, str, str]) -> NDArray[np.intp]:
    """For each TOPOLOGIES index, the flat branch index when the stages run in ``order`` (root 0 =
    '+')."""
    index = []
    for code in TOPOLOGIES:
        bits = dict(zip("wes", code, strict=True))
        flat = 0
        for stage in order:
            flat = 2 * flat + (1 - int(bits[stage]))
        index.append(flat)
    return np.array(index)


_OPW_ORDER = ("s", "e", "w")
_UR_ORDER = ("s", "w", "e")


def _two(plus: NDArray[np.float64], minus: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.stack([plus, minus], axis=1).reshape(-1)


def _free_angle(
    angle: NDArray[np.float64],
    free: NDArray[np.bool_],
    previous: NDArray[np.float64] | None,
    poses: NDArray[np.intp],
    joint: int,
) -> NDArray[np.float64]:
    if free.any():
        angle = angle.copy()
        angle[free] = 0.0 if previous is None else previous[poses[free], joint]
    return angle


_STAGE_JOINTS = {"s": "q1", "e": "q3", "w": "q5"}


def _finish(
    q_stages: list[NDArray[np.float64]],
    n: int,
    order: tuple[str, str, str],
    valid_stages,
    double_stages,
    seeding: bool,
) -> ClosedFormBranches:
    """Assemble (N, 8, 6) in TOPOLOGIES order from flat (8N,) joint angles and per-stage flags.

    ``seeding``: keep the angles of branches without an exact root (arccos clamped), as refinement
        seeds.
    """
    q = np.remainder(np.stack(q_stages, axis=1) + np.pi, 2.0 * np.pi) - np.pi
    q = q.reshape(n, 8, 6)
    valid = np.ones((n, 8), dtype=bool)
    singular = np.zeros((n, 8), dtype=bool)
    failed = np.full((n, 8), "", dtype="<U2")
    canonical = np.broadcast_to(np.arange(8), (n, 8)).copy()
    for level, (ok, double) in enumerate(zip(valid_stages, double_stages, strict=True)):
        repeat = 8 // ok.reshape(n, -1).shape[1]
        reached = np.repeat(ok.reshape(n, -1), repeat, axis=1)
        failed[valid & ~reached] = _STAGE_JOINTS[order[level]]
        valid &= reached
        flag = np.repeat(double.reshape(n, -1), repeat, axis=1)
        singular |= flag
        bit = 4 >> level
        # the '-' root of a double stage is the '+' one (looked up on the canonical branch above it)
        canonical = np.where(
            np.take_along_axis(flag, canonical, axis=1), canonical & ~bit, canonical
        )
    permutation = _permutation(order)
    inverse = np.argsort(permutation)
    q = q[:, permutation]
    valid = valid[:, permutation]
    if not seeding:
        q[~valid] = 0.0
    duplicate = inverse[canonical][:, permutation]
    duplicate = np.where(duplicate == np.arange(8), -1, duplicate)
    singular = singular[:, permutation] & valid
    return ClosedFormBranches(q, valid, singular, duplicate, failed[:, permutation])


def solve_opw(chain: Chain, poses: NDArray[np.float64], previous: NDArray[np.float64] | None = None,
              seeding: bool = False) -> ClosedFormBranches:
    """Eight branches of the OPW family for flange poses (N, 4, 4) in the base frame (see the
    module)."""
    h, p = chain.h, chain.p
    n = poses.shape[0]
    margin = SEED_ELBOW_MARGIN if seeding else 0.0
    r06 = poses[:, :3, :3] @ chain.rotation_tool.T
    x = poses[:, :3, 3] - r06 @ p[6] - p[0]
    pose1 = np.arange(n)
    plus, minus, ok1, double1, free1 = subproblem4(
        x, h[1], h[0], np.full(n, float(h[1] @ (p[1] + p[2] + p[3]))), margin
    )
    q1 = _free_angle(_two(plus, minus), np.repeat(free1, 2), previous, np.repeat(pose1, 2), 0)
    pose2 = np.repeat(pose1, 2)
    y = rotate(h[0], -q1, x[pose2]) - p[1]
    plus, minus, ok3, double3, _ = subproblem3(p[3], -p[2], h[2], np.linalg.norm(y, axis=1), margin)
    q3 = _two(plus, minus)
    pose4, branch4 = np.repeat(pose2, 2), np.repeat(np.arange(2 * n), 2)
    q1 = q1[branch4]
    q2, _ = subproblem1(p[2] + rotate(h[2], q3, p[3]), y[branch4], h[1])
    r03 = rotations(h[0], q1) @ rotations(h[1], q2) @ rotations(h[2], q3)
    wrist = np.swapaxes(r03, 1, 2) @ r06[pose4]
    target6 = wrist @ h[5]
    plus, minus, ok5, double5, _ = subproblem4(h[3], h[5], h[4], target6 @ h[3], margin)
    q5 = _two(plus, minus)
    branch8 = np.repeat(np.arange(4 * n), 2)
    pose8 = pose4[branch8]
    q4, free4 = subproblem1(rotate(h[4], q5, h[5]), target6[branch8], h[3])
    q4 = _free_angle(q4, free4, previous, pose8, 3)
    rest = np.swapaxes(rotations(h[3], q4) @ rotations(h[4], q5), 1, 2) @ wrist[branch8]
    v = perpendicular(h[5])
    q6, _ = subproblem1(v, rest @ v, h[5])
    stages = [q1[branch8], q2[branch8], q3[branch8], q4, q5, q6]
    return _finish(
        stages,
        n,
        _OPW_ORDER,
        (ok1, ok3, ok5),
        (double1 | free1, double3, double5 | free4[::2]),
        seeding,
    )


def solve_three_parallel(
    chain: Chain,
    poses: NDArray[np.float64],
    previous: NDArray[np.float64] | None = None,
    seeding: bool = False,
) -> ClosedFormBranches:
    """Eight branches of the UR family for flange poses (N, 4, 4) in the base frame (see the
    module)."""
    h, p = chain.h, chain.p
    n = poses.shape[0]
    margin = SEED_ELBOW_MARGIN if seeding else 0.0
    s3, s4 = float(np.sign(h[1] @ h[2])), float(np.sign(h[1] @ h[3]))
    r06 = poses[:, :3, :3] @ chain.rotation_tool.T
    e = poses[:, :3, 3] - r06 @ p[6] - p[0]
    pose1 = np.arange(n)
    delta = float(h[1] @ (p[1] + p[2] + p[3] + p[4]))
    plus, minus, ok1, double1, free1 = subproblem4(e, h[1], h[0], np.full(n, delta), margin)
    pose2 = np.repeat(pose1, 2)
    q1 = _free_angle(_two(plus, minus), np.repeat(free1, 2), previous, pose2, 0)
    r1 = rotations(h[0], q1)
    r1t_r06 = np.swapaxes(r1, 1, 2) @ r06[pose2]
    plus, minus, ok5, double5, _ = subproblem4(h[1], h[5], h[4], r1t_r06 @ h[5] @ h[1], margin)
    q5 = _two(plus, minus)
    branch4 = np.repeat(np.arange(2 * n), 2)
    pose4 = pose2[branch4]
    q1_4 = q1[branch4]
    theta, free6 = subproblem1(
        rotate(h[4], -q5, h[1]), np.einsum("nji,nj->ni", r06[pose4], r1[branch4] @ h[1]), h[5]
    )
    q6 = _free_angle(-theta, free6, previous, pose4, 5)
    r24 = r1t_r06[branch4] @ np.swapaxes(rotations(h[4], q5) @ rotations(h[5], q6), 1, 2)
    v = perpendicular(h[1])
    phi, _ = subproblem1(v, r24 @ v, h[1])
    y = np.einsum("nji,nj->ni", r1[branch4], e[pose4]) - p[1] - r24 @ p[4]
    plus, minus, ok3, double3, _ = subproblem3(p[3], -p[2], h[2], np.linalg.norm(y, axis=1), margin)
    q3 = _two(plus, minus)
    branch8 = np.repeat(np.arange(4 * n), 2)
    q2, _ = subproblem1(p[2] + rotate(h[2], q3, p[3]), y[branch8], h[1])
    q4 = s4 * (phi[branch8] - q2 - s3 * q3)
    stages = [q1_4[branch8], q2, q3, q4, q5[branch8], q6[branch8]]
    return _finish(
        stages,
        n,
        _UR_ORDER,
        (ok1, ok5, ok3),
        (double1 | free1, double5 | free6[::2], double3),
        seeding,
    )


SOLVERS = {"opw": solve_opw, "three_parallel": solve_three_parallel}
"""The closed form of each closed-form geometry class."""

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
