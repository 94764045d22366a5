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
is returned in [-pi, pi]: the theta offsets of joints 1-3 are folded into the
vectors before the ``atan2`` (a rotation by ``-o``, an exact swap for the
multiples of pi/2 of the Powerball), those of the wrist by ``math.remainder``.
The per-geometry constants are computed once (:func:`kernel_constants`) and
the kernel :func:`solve_branches` works on plain floats and tuples, for the
single-pose call time (a few microseconds); :func:`solve_analytic` wraps it
in :class:`Branch` objects.

Degenerate cases: stretched or folded elbow (the two elbow branches
coincide), wrist centre on axis 1 (theta1 = previous or 0, both shoulder
branches coincide) and wrist singularity sin(t5) = 0 (theta4 = previous or 0,
theta6 solved, both wrist branches coincide). Coinciding branches are
reported once: the others carry ``duplicate_of``.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any, NamedTuple

from .geometry import NominalGeometry
from .topology import BRANCH_COUNT

SEED_ELBOW_MARGIN = 0.2
"""When seeding refinement, the elbow angle is kept this far (rad) from stretched/folded: a
calibrated arm's reach differs by millimetres, which moves a near-stretched elbow by ~0.1 rad; a
seed on the far side of the stretched configuration would leave the damped Newton in the singular
valley between the two branches."""

REACH_TOLERANCE = 1e-12
"""|cos(beta)| up to 1 + this is clamped to 1 (a wrist-centre distance error of ~1e-13 m)."""

SINGULAR_TOLERANCE = 1e-12
"""Elbow singular (stretched or folded) when 1 - |cos(beta)| is below this."""
SHOULDER_TOLERANCE = 1e-10
"""Shoulder singular when the wrist centre is closer than this (m) to axis 1 (theta1 free)."""
WRIST_TOLERANCE = 1e-10
"""Wrist singular when |sin(theta5)| is below this; the pose error of fixing theta4 is below it too.
"""

HALF_PI = 0.5 * math.pi


class Branch(NamedTuple):
    """One analytic branch: joint angles in [-pi, pi], singularity note, duplicate index."""

    q: tuple[float, ...]  # six joint angles, rad
    singular: str  # "" when regular, else e.g. "elbow stretched, wrist (joints 4 and 6 coupled)"
    duplicate_of: int  # -1, or the index of the branch this one coincides with


class AnalyticSolution(NamedTuple):
    branches: tuple[Branch, ...] | None  # eight branches in Table 4.3 order, None if unreachable
    reason: str | None  # why unreachable


class KernelConstants(NamedTuple):
    """Per-geometry constants of :func:`solve_branches` (lengths in m, unit vectors of the theta
    offsets)."""

    d1: float
    d6: float
    a2: float
    d4: float
    lengths_squared: float  # a2^2 + d4^2
    half_inverse: float  # 1 / (2 a2 d4)
    o1: float
    unit1: tuple[float, float]  # (cos o1, sin o1), exact for multiples of pi/2
    unit2: tuple[float, float]
    unit3: tuple[float, float]
    o4: float
    o5: float
    o6: float
    inner: float  # |a2 - d4|, the reach of the folded arm
    outer: float  # a2 + d4


def unit_vector(angle: float) -> tuple[float, float]:
    """``(cos, sin)`` of an angle, exactly (0, +-1) or (+-1, 0) at multiples of pi/2 (rotation =
    exact swap)."""
    c, s = math.cos(angle), math.sin(angle)
    if abs(c) < 1e-15:
        return 0.0, math.copysign(1.0, s)
    if abs(s) < 1e-15:
        return math.copysign(1.0, c), 0.0
    return c, s


@lru_cache(maxsize=64)
def kernel_constants(geometry: NominalGeometry) -> KernelConstants:
    """The constants :func:`solve_branches` needs for this geometry (computed once per geometry)."""
    o1, o2, o3, o4, o5, o6 = geometry.theta_offsets
    a2, d4 = geometry.a2, geometry.d4
    return KernelConstants(
        geometry.d1,
        geometry.d6,
        a2,
        d4,
        a2 * a2 + d4 * d4,
        0.5 / (a2 * d4),
        o1,
        unit_vector(o1),
        unit_vector(o2),
        unit_vector(o3),
        o4,
        o5,
        o6,
        abs(a2 - d4),
        a2 + d4,
    )


def reach_reason(distance: float, geometry: NominalGeometry | KernelConstants) -> str:
    if isinstance(geometry, KernelConstants):
        inner, outer = geometry.inner, geometry.outer
    else:
        inner, outer = abs(geometry.a2 - geometry.d4), geometry.a2 + geometry.d4
    return (f"unreachable: the wrist centre is {distance:.6f} m from the shoulder, "
            f"the arm reaches {inner:.6f} m to {outer:.6f} m")


Branches = tuple[list[tuple[float, ...]] | None, list[str] | str | None, list[int] | None]


def solve_branches(constants: KernelConstants, rows, previous: tuple[float, ...] | None = None,
                   seeding: bool = False) -> Branches:
    """The eight branches for the flange pose whose first three rows (of four numbers) are ``rows``.

    Returns ``(qs, notes, duplicates)``: ``qs`` eight 6-tuples of joint angles in
    [-pi, pi] (Table 4.3 order); ``notes`` None when every branch is regular,
    else the eight singularity notes; ``duplicates`` None, or per branch the index
    of the branch it coincides with (-1 when distinct). An unreachable pose
    gives ``(None, reason, None)``. ``previous`` and ``seeding`` as in
    :func:`solve_analytic`.
    """
    atan2 = math.atan2
    sqrt = math.sqrt
    d1, d6, a2, d4 = constants.d1, constants.d6, constants.a2, constants.d4
    lengths_squared, half_inverse = constants.lengths_squared, constants.half_inverse
    o1, o4, o5, o6 = constants.o1, constants.o4, constants.o5, constants.o6
    (c1o, s1o), (c2o, s2o), (c3o, s3o) = constants.unit1, constants.unit2, constants.unit3
    (r00, _, r02, px), (r10, _, r12, py), (r20, _, r22, pz) = rows[0], rows[1], rows[2]

    # 1. wrist centre from the shoulder (eq. 4.4-4.5)
    wx = px - d6 * r02
    wy = py - d6 * r12
    wz = pz - d6 * r22 - d1
    horizontal_squared = wx * wx + wy * wy
    distance_squared = horizontal_squared + wz * wz

    # 2. elbow, law of cosines (eq. 4.6): beta = t3 + pi/2, elbow up beta >= 0
    cos_beta = (distance_squared - lengths_squared) * half_inverse
    elbow_note = ""
    if seeding:
        limit = math.cos(SEED_ELBOW_MARGIN)
        cos_beta = max(-limit, min(limit, cos_beta))
    elif cos_beta >= 1.0 - SINGULAR_TOLERANCE:
        if cos_beta > 1.0 + REACH_TOLERANCE:
            return None, reach_reason(sqrt(distance_squared), constants), None
        cos_beta, elbow_note = (
            min(cos_beta, 1.0),
            "elbow stretched",
        )  # not snapped: q3 keeps its digits
    elif cos_beta <= -1.0 + SINGULAR_TOLERANCE:
        if cos_beta < -1.0 - REACH_TOLERANCE:
            return None, reach_reason(sqrt(distance_squared), constants), None
        cos_beta, elbow_note = max(cos_beta, -1.0), "elbow folded"
    sin_beta = sqrt(1.0 - cos_beta * cos_beta)
    inverse_square = 1.0 / distance_squared if distance_squared > 0.0 else 0.0
    lateral = a2 + d4 * cos_beta  # P of subproblem 2; Q = d4 sin(beta) = d4 cos(t3)
    along = d4 * sin_beta
    sin3 = -cos_beta  # t3 = beta - pi/2: sin t3 = -cos(beta), cos t3 = +-sin(beta)
    elbows = []
    for first, sign in ((0, 1.0), (4, -1.0)) if not elbow_note else ((0, 1.0),):
        cos3 = sign * sin_beta
        q_along = sign * along
        # (P + iQ) e^{-i o2}: theta2 - o2 straight from atan2; e^{i (o2 - t3)} / |w|^2 turns it into
        # phi = t2 - t3
        elbows.append(
            (
                first,
                lateral * c2o + q_along * s2o,
                q_along * c2o - lateral * s2o,
                (c2o * cos3 + s2o * sin3) * inverse_square,
                (s2o * cos3 - c2o * sin3) * inverse_square,
                atan2(sin3 * c3o - cos3 * s3o, cos3 * c3o + sin3 * s3o),
            )
        )

    # 3. shoulder, subproblem 2 (eq. 4.7): right puts the wrist centre on -x1
    shoulder_note = ""
    if horizontal_squared < SHOULDER_TOLERANCE * SHOULDER_TOLERANCE:
        t1 = (previous[0] if previous is not None else 0.0) + o1
        c1, s1 = math.cos(t1), math.sin(t1)
        u = c1 * wx + s1 * wy
        if not seeding:
            shoulder_note = "shoulder (wrist centre on axis 1)"
    else:
        horizontal = sqrt(horizontal_squared)
        scale = -1.0 / horizontal
        c1, s1, u = wx * scale, wy * scale, -horizontal
    q1 = atan2(s1 * c1o - c1 * s1o, c1 * c1o + s1 * s1o)
    # per shoulder: theta1, u = x1 . w and rows 0, 1 of Rz(-t1) R (columns 0 and 2)
    n00, n02 = c1 * r00 + s1 * r10, c1 * r02 + s1 * r12
    m10, m12 = c1 * r10 - s1 * r00, c1 * r12 - s1 * r02
    pi = math.pi
    shoulders: tuple[tuple[Any, ...], ...] = ((0, q1, u, n00, n02, m10, m12),)
    if not shoulder_note:
        shoulders += ((1, q1 - pi if q1 > 0.0 else q1 + pi, -u, -n00, -n02, -m10, -m12),)
    wrist_offsets = o4 != 0.0 or o5 != 0.0 or o6 != 0.0
    rem = math.remainder
    two_pi = 2.0 * pi

    qs: list = [None] * BRANCH_COUNT
    wrist_singular: list[int] = []
    for first, p2, q2_along, ec, es, q3 in elbows:
        for shoulder, q1, u, n00, n02, m10, m12 in shoulders:
            k = first + shoulder  # Table 4.3 order: k = 4 elbow + 2 wrist + shoulder
            # e^{i (t2 - o2)} ~ (P' + i Q')(u - i wz)
            x2 = p2 * u + q2_along * wz
            y2 = q2_along * u - p2 * wz
            cp = x2 * ec - y2 * es  # phi = t2 - t3
            sp = x2 * es + y2 * ec
            # 4. wrist: M = 4R6 = Ry(-phi) Rz(-t1) R  (eq. 4.8)
            m00, m02 = cp * n00 - sp * r20, cp * n02 - sp * r22
            m20, m22 = sp * n00 + cp * r20, sp * n02 + cp * r22
            s5_squared = m02 * m02 + m12 * m12
            s5 = sqrt(s5_squared)
            if s5 < WRIST_TOLERANCE:
                t4 = (previous[3] if previous is not None else 0.0) + o4
                c4, s4 = math.cos(t4), math.sin(t4)
                t4 = atan2(s4, c4)
                t6 = atan2(c4 * m10 - s4 * m00, m22 * (c4 * m00 + s4 * m10) + s5 * m20)
                wrist_singular.append(k)
            else:  # cos t4 = -m02 / s5, sin t4 = -m12 / s5; the t6 arguments scaled by s5 > 0
                t4 = atan2(-m12, -m02)
                t6 = atan2(m12 * m00 - m02 * m10, s5_squared * m20 - m22 * (m02 * m00 + m12 * m10))
            t5 = atan2(s5, m22)
            q2 = atan2(y2, x2)
            if wrist_offsets:
                q4 = rem(t4 - o4, two_pi) if o4 else t4
                q5 = rem(t5 - o5, two_pi) if o5 else t5
                q6 = rem(t6 - o6, two_pi) if o6 else t6
                q5_down = rem(-t5 - o5, two_pi) if o5 else -t5
            else:
                q4, q5, q6, q5_down = t4, t5, t6, -t5
            qs[k] = (q1, q2, q3, q4, q5, q6)
            # wrist down: (t4 + pi, -t5, t6 + pi), still in [-pi, pi]
            qs[k + 2] = (
                q1,
                q2,
                q3,
                q4 - pi if q4 > 0.0 else q4 + pi,
                q5_down,
                q6 - pi if q6 > 0.0 else q6 + pi,
            )
    if not (elbow_note or shoulder_note or wrist_singular):
        return qs, None, None
    return _singular_branches(qs, elbow_note, shoulder_note, wrist_singular, seeding)


def _singular_branches(qs: list, elbow_note: str, shoulder_note: str, wrist_singular: list[int],
                       seeding: bool) -> Branches:
    """Notes and duplicate indices when a singularity made some branches coincide."""
    notes: list[str] = [""] * BRANCH_COUNT
    duplicates = [-1] * BRANCH_COUNT
    for k in range(BRANCH_COUNT):
        if qs[k] is not None:
            wrist = (
                "wrist (joints 4 and 6 coupled)"
                if (k if k % 4 < 2 else k - 2) in wrist_singular
                else ""
            )
            notes[k] = ", ".join(n for n in (elbow_note, shoulder_note, wrist) if n)
            if wrist and not seeding and k % 4 >= 2:  # the wrist-down twin of a wrist singularity
                qs[k] = qs[k - 2]
                duplicates[k] = k - 2
    for k in range(BRANCH_COUNT):
        if qs[k] is None:  # coincides with the branch of the same wrist bit on the canonical side
            source = k - 4 if elbow_note and k >= 4 else k
            source = source - 1 if shoulder_note and source % 2 == 1 else source
            qs[k], notes[k] = qs[source], notes[source]
            duplicates[k] = source if duplicates[source] < 0 else duplicates[source]
    return qs, notes, duplicates


def solve_analytic(
    geometry: NominalGeometry,
    rotation: list[list[float]],
    position: list[float],
    previous: tuple[float, ...] | None = None,
    seeding: bool = False,
) -> AnalyticSolution:
    """All eight branches for the flange pose ``(rotation, position)`` in the base frame.

    ``previous`` (encoder angles) fixes theta1 and theta4 at the shoulder and
    wrist singularities. ``seeding`` (for refinement of a non-nominal model)
    returns eight distinct seeds even for out-of-reach or singular poses: the
    elbow is kept :data:`SEED_ELBOW_MARGIN` from stretched/folded, and no
    branch is marked as a duplicate.
    """
    rows = [(*rotation[i], position[i]) for i in range(3)]
    qs, notes, duplicates = solve_branches(kernel_constants(geometry), rows, previous, seeding)
    if qs is None:
        return AnalyticSolution(None, str(notes))
    if notes is None:
        return AnalyticSolution(tuple(Branch(q, "", -1) for q in qs), None)
    return AnalyticSolution(tuple(Branch(q, note, duplicate) for q, note, duplicate in zip(
        qs, notes, duplicates or [-1] * BRANCH_COUNT, strict=True)), None)
