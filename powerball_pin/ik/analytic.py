"""Closed-form IK of the nominal-type geometry for one pose, in scalar ``math`` code.

Thesis section 4.2 and appendix A, written in DH angles ``t_i = q_i + o_i``
so that any theta offsets work (``o`` = theta offsets):

1. Wrist centre relative to the shoulder (eq. 4.4-4.5):
   ``w = p - d6 R e_z - d1 e_z``.
2. Elbow by the law of cosines (eq. 4.6): with ``beta = t3 + pi/2`` (0 when
   the arm is stretched), ``cos(beta) = (|w|^2 - a2^2 - d4^2) / (2 a2 d4)``;
   elbow up is ``beta = +arccos(...)`` (thesis: ``theta3 = +(pi - arccos(...))``).
3. Shoulder by Paden-Kahan subproblem 2 (eq. 4.7): ``w = Rz(t1) Ry(q2) p(q3)``;
   the first solution of appendix A (``c = a k1 + b k2 + gamma k1 x k2``,
   ``gamma >= 0``), "shoulder right", puts the wrist centre on the negative
   x axis of DH frame 1: ``t1 = atan2(-w_y, -w_x)``; shoulder left is
   ``t1 = atan2(w_y, w_x)``. Then with ``P = a2 + d4 cos(beta)``,
   ``Q = d4 sin(beta)`` and ``u = x1 . w``: ``t2 = atan2(Q, P) - atan2(w_z, u)``.
4. Wrist (eq. 4.8-4.9): ``R03 = Rz(t1) Ry(t2 - t3)``, ``4R6 = R03^T R =
   Rz(t4) Ry(-t5) Rz(t6)``; wrist up ``t5 = atan2(sqrt(m13^2 + m23^2), m33) >= 0``,
   ``t4 = atan2(-m23, -m13)``; ``t6`` solves ``Rz(t6) = Ry(t5) Rz(-t4) 4R6``
   (exact given t4 and t5, robust near t5 = 0). Wrist down is
   ``(t4 + pi, -t5, t6 + pi)``.

The cosines and sines of theta1, theta2 - theta3 and theta4 come from unit
vectors and complex products rather than trigonometric calls, and every angle
is returned in [-pi, pi] (``math.remainder``).

Degenerate cases: stretched or folded elbow (the two elbow branches
coincide), wrist centre on axis 1 (theta1 = previous or 0, both shoulder
branches coincide) and wrist singularity sin(t5) = 0 (theta4 = previous or 0,
theta6 solved, both wrist branches coincide). Coinciding branches are
reported once: the others carry ``duplicate_of``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .geometry import NominalGeometry
from .topology import BRANCH_COUNT

SEED_ELBOW_MARGIN = 0.02
"""When seeding refinement, the elbow angle is kept this far (rad) from stretched/folded."""

REACH_TOLERANCE = 1e-12
"""|cos(beta)| up to 1 + this is clamped to 1 (a wrist-centre distance error of ~1e-13 m)."""

SINGULAR_TOLERANCE = 1e-12
"""Elbow singular (stretched or folded) when 1 - |cos(beta)| is below this."""
SHOULDER_TOLERANCE = 1e-10
"""Shoulder singular when the wrist centre is closer than this (m) to axis 1 (theta1 free)."""
WRIST_TOLERANCE = 1e-10
"""Wrist singular when |sin(theta5)| is below this; the pose error of fixing theta4 is below it too."""

HALF_PI = 0.5 * math.pi


class Branch(NamedTuple):
    """One analytic branch: joint angles in [-pi, pi], singularity note, duplicate index."""

    q: tuple[float, float, float, float, float, float]
    singular: str  # "" when regular, else e.g. "elbow stretched, wrist (joints 4 and 6 coupled)"
    duplicate_of: int  # -1, or the index of the branch this one coincides with


class AnalyticSolution(NamedTuple):
    branches: tuple[Branch, ...] | None  # eight branches in Table 4.3 order, None if unreachable
    reason: str | None  # why unreachable


def reach_reason(distance: float, geometry: NominalGeometry) -> str:
    inner = abs(geometry.a2 - geometry.d4)
    outer = geometry.a2 + geometry.d4
    return (f"unreachable: the wrist centre is {distance:.6f} m from the shoulder, "
            f"the arm reaches {inner:.6f} m to {outer:.6f} m")


def solve_analytic(geometry: NominalGeometry, rotation: list[list[float]], position: list[float],
                   previous: tuple[float, ...] | None = None, seeding: bool = False) -> AnalyticSolution:
    """All eight branches for the flange pose ``(rotation, position)`` in the base frame.

    ``previous`` (encoder angles) fixes theta1 and theta4 at the shoulder and
    wrist singularities. ``seeding`` (for refinement of a non-nominal model)
    returns eight distinct seeds even for out-of-reach or singular poses: the
    elbow is kept :data:`SEED_ELBOW_MARGIN` from stretched/folded, and no
    branch is marked as a duplicate.
    """
    rem = math.remainder
    two_pi = 2.0 * math.pi
    pi = math.pi
    d1, a2, d4, d6 = geometry.d1, geometry.a2, geometry.d4, geometry.d6
    o1, o2, o3, o4, o5, o6 = geometry.theta_offsets
    (r00, _, r02), (r10, _, r12), (r20, _, r22) = rotation
    px, py, pz = position

    # 1. wrist centre from the shoulder (eq. 4.4-4.5)
    wx = px - d6 * r02
    wy = py - d6 * r12
    wz = pz - d6 * r22 - d1
    distance_squared = wx * wx + wy * wy + wz * wz

    # 2. elbow, law of cosines (eq. 4.6): beta = t3 + pi/2, elbow up beta >= 0
    cos_beta = (distance_squared - a2 * a2 - d4 * d4) / (2.0 * a2 * d4)
    elbow_note = ""
    if seeding:
        limit = math.cos(SEED_ELBOW_MARGIN)
        cos_beta = max(-limit, min(limit, cos_beta))
    elif cos_beta >= 1.0 - SINGULAR_TOLERANCE:
        if cos_beta > 1.0 + REACH_TOLERANCE:
            return AnalyticSolution(None, reach_reason(math.sqrt(distance_squared), geometry))
        cos_beta, elbow_note = 1.0, "elbow stretched"
    elif cos_beta <= -1.0 + SINGULAR_TOLERANCE:
        if cos_beta < -1.0 - REACH_TOLERANCE:
            return AnalyticSolution(None, reach_reason(math.sqrt(distance_squared), geometry))
        cos_beta, elbow_note = -1.0, "elbow folded"
    sin_beta = math.sqrt(1.0 - cos_beta * cos_beta)
    lateral = a2 + d4 * cos_beta  # P of subproblem 2; Q = d4 sin(beta) = d4 cos(t3)
    inverse_square = 1.0 / distance_squared if distance_squared > 0.0 else 0.0
    beta_up = math.acos(cos_beta)

    # 3. shoulder, subproblem 2 (eq. 4.7): right puts the wrist centre on -x1
    horizontal = math.sqrt(wx * wx + wy * wy)
    shoulder_note = ""
    if horizontal < SHOULDER_TOLERANCE:
        t1 = (previous[0] if previous is not None else 0.0) + o1
        c1, s1 = math.cos(t1), math.sin(t1)
        u = c1 * wx + s1 * wy
        if not seeding:
            shoulder_note = "shoulder (wrist centre on axis 1)"
    else:
        c1, s1, u = -wx / horizontal, -wy / horizontal, -horizontal
    q1 = rem(math.atan2(s1, c1) - o1, two_pi)
    # per shoulder: theta1, u = x1 . w and rows 0, 1 of Rz(-t1) R (columns 0 and 2)
    n00, n02 = c1 * r00 + s1 * r10, c1 * r02 + s1 * r12
    m10, m12 = c1 * r10 - s1 * r00, c1 * r12 - s1 * r02
    shoulders = ((q1, u, n00, n02, m10, m12), (q1 - pi if q1 > 0.0 else q1 + pi, -u, -n00, -n02, -m10, -m12))
    if shoulder_note:
        shoulders = shoulders[:1]
    t4_previous = (previous[3] if previous is not None else 0.0) + o4

    branches: list[Branch | None] = [None] * BRANCH_COUNT
    for elbow in (0, 1) if not elbow_note else (0,):
        cos3 = sin_beta if elbow == 0 else -sin_beta  # t3 = beta - pi/2
        sin3 = -cos_beta
        q3 = rem((beta_up if elbow == 0 else -beta_up) - HALF_PI - o3, two_pi)
        along = d4 * cos3
        for shoulder, (q1, u, n00, n02, m10, m12) in enumerate(shoulders):
            # e^{i t2} ~ (P + i Q)(u - i wz), modulus |w|^2
            x2 = lateral * u + along * wz
            y2 = along * u - lateral * wz
            q2 = rem(math.atan2(y2, x2) - o2, two_pi)
            cp = (x2 * cos3 + y2 * sin3) * inverse_square  # phi = t2 - t3
            sp = (y2 * cos3 - x2 * sin3) * inverse_square
            # 4. wrist: M = 4R6 = Ry(-phi) Rz(-t1) R  (eq. 4.8)
            m00, m02 = cp * n00 - sp * r20, cp * n02 - sp * r22
            m20, m22 = sp * n00 + cp * r20, sp * n02 + cp * r22
            s5 = math.sqrt(m02 * m02 + m12 * m12)
            if s5 < WRIST_TOLERANCE:
                c4, s4 = math.cos(t4_previous), math.sin(t4_previous)
                wrist_note = "wrist (joints 4 and 6 coupled)"
            else:
                c4, s4 = -m02 / s5, -m12 / s5
                wrist_note = ""
            t4 = math.atan2(s4, c4)
            t5 = math.atan2(s5, m22)
            t6 = math.atan2(c4 * m10 - s4 * m00, m22 * (c4 * m00 + s4 * m10) + s5 * m20)
            note = ", ".join(n for n in (elbow_note, shoulder_note, wrist_note) if n) if (
                elbow_note or shoulder_note or wrist_note) else ""
            k = 4 * elbow + shoulder
            q4 = rem(t4 - o4, two_pi) if o4 else t4
            q5 = rem(t5 - o5, two_pi) if o5 else t5
            q6 = rem(t6 - o6, two_pi) if o6 else t6
            branches[k] = Branch((q1, q2, q3, q4, q5, q6), note, -1)
            if wrist_note and not seeding:
                branches[k + 2] = Branch((q1, q2, q3, q4, q5, q6), note, k)
            else:  # wrist down: (t4 + pi, -t5, t6 + pi), still in [-pi, pi]
                q5 = -t5 - o5
                branches[k + 2] = Branch((q1, q2, q3, q4 - pi if q4 > 0.0 else q4 + pi,
                                          rem(q5, two_pi) if o5 else q5, q6 - pi if q6 > 0.0 else q6 + pi), note, -1)
    for k in range(BRANCH_COUNT):
        if branches[k] is None:  # coincides with the branch of the same wrist bit on the canonical side
            source = k - 4 if elbow_note and k >= 4 else k
            source = source - 1 if shoulder_note and source % 2 == 1 else source
            source_branch = branches[source]
            canonical = source if source_branch.duplicate_of < 0 else source_branch.duplicate_of
            branches[k] = Branch(source_branch.q, source_branch.singular, canonical)
    return AnalyticSolution(tuple(branches), None)
