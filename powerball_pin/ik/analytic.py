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
The per-geometry constants are computed once (:func:`kernel_constants`); the
kernel that evaluates these equations is :mod:`powerball_pin.ik.nominal_kernel`
(compiled with Numba when installed, the same code interpreted otherwise), the
vectorised NumPy form for a batch without Numba :mod:`powerball_pin.ik.batch`.

Degenerate cases: stretched or folded elbow (the two elbow branches
coincide; beta is snapped to 0 or pi), wrist centre on axis 1 (theta1 = previous or 0, both shoulder
branches coincide) and wrist singularity sin(t5) = 0 (theta4 = previous or 0,
theta6 solved, both wrist branches coincide). Coinciding branches are
reported once: the others carry ``duplicate_of``.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

from .geometry import NominalGeometry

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

# status of the kernel (powerball_pin.ik.nominal_kernel.pose_branches) for one pose
REACHABLE = 0
UNREACHABLE_POSE = 1
BAD_POSE = 2
BAD_PREVIOUS = 3

# branch flag bits
DUPLICATE_MASK = 15
"""Bits 0-3: 1 + the index of the branch this one coincides with (0: distinct)."""
ELBOW_STRETCHED = 16
ELBOW_FOLDED = 32
SHOULDER = 64
WRIST = 128
SINGULAR_MASK = ELBOW_STRETCHED | ELBOW_FOLDED | SHOULDER | WRIST
WITHIN = 256
"""Inside the joint limits within LIMIT_TOLERANCE."""
NEAR = 512
"""Outside by more than LIMIT_TOLERANCE but at most MAX_ROUNDOFF_TOLERANCE (recheck)."""
UNREACHABLE = 1024


def branch_note(flags: int) -> str:
    """The singularity note of a branch from its kernel flags.

    Args:
        flags: the branch's kernel flag bits (ELBOW_STRETCHED, ELBOW_FOLDED, SHOULDER, WRIST).

    Returns:
        E.g. ``"elbow stretched, wrist (joints 4 and 6 coupled)"``; "" when regular.
    """
    notes = []
    if flags & ELBOW_STRETCHED:
        notes.append("elbow stretched")
    elif flags & ELBOW_FOLDED:
        notes.append("elbow folded")
    if flags & SHOULDER:
        notes.append("shoulder (wrist centre on axis 1)")
    if flags & WRIST:
        notes.append("wrist (joints 4 and 6 coupled)")
    return ", ".join(notes)


HALF_PI = 0.5 * math.pi


class KernelConstants(NamedTuple):
    """Per-geometry constants of the Powerball kernel (lengths in m, unit vectors of the theta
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
    """``(cos, sin)`` of an angle, exact at multiples of pi/2 (the rotation is an exact swap).

    Args:
        angle: rad.

    Returns:
        ``(cos, sin)``; exactly (0, +-1) or (+-1, 0) where the other is below 1e-15.
    """
    c, s = math.cos(angle), math.sin(angle)
    if abs(c) < 1e-15:
        return 0.0, math.copysign(1.0, s)
    if abs(s) < 1e-15:
        return math.copysign(1.0, c), 0.0
    return c, s


@lru_cache(maxsize=64)
def kernel_constants(geometry: NominalGeometry) -> KernelConstants:
    """The constants the kernel needs for this geometry (computed once per geometry).

    Args:
        geometry: a Powerball-type DH geometry (d1, a2, d4, d6 in m, theta offsets in rad).

    Returns:
        The :class:`KernelConstants` (lengths, their squares and ratios, offsets as unit vectors).
    """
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
    """Why a wrist centre is out of reach: the elbow's annulus ``|a2 - d4| <= r <= a2 + d4``.

    Args:
        distance: the wrist centre's distance from the shoulder, m.
        geometry: the geometry (or its kernel constants) giving a2 and d4.

    Returns:
        ``"unreachable: the wrist centre is ... m from the shoulder, the arm reaches ... m to
        ... m"``.
    """
    if isinstance(geometry, KernelConstants):
        inner, outer = geometry.inner, geometry.outer
    else:
        inner, outer = abs(geometry.a2 - geometry.d4), geometry.a2 + geometry.d4
    return (f"unreachable: the wrist centre is {distance:.6f} m from the shoulder, "
            f"the arm reaches {inner:.6f} m to {outer:.6f} m")
