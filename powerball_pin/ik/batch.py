"""Vectorised closed-form IK: all eight branches for N poses, no Python loop over poses.

Same equations as :mod:`powerball_pin.ik.analytic` (thesis eq. 4.4-4.9) in
NumPy over (N,) arrays, written with as few transcendental calls as
possible: the cosines and sines of theta1, theta2 - theta3 and theta4 come from
the geometry (unit vectors and complex products), and each returned angle is
one ``arctan2`` of a vector rotated by its theta offset, so it is already in
(-pi, pi]. At exact singularities the coinciding branches are all kept (each
flagged ``singular``); unreachable poses have ``valid`` False and joint
angles 0, never NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .analytic import REACH_TOLERANCE, SEED_ELBOW_MARGIN, SHOULDER_TOLERANCE, SINGULAR_TOLERANCE, WRIST_TOLERANCE
from .geometry import NominalGeometry
from .limits import LIMIT_TOLERANCE
from .topology import TOPOLOGIES


@dataclass(frozen=True)
class BatchIKResult:
    """IK of N poses; branch axis in :data:`TOPOLOGIES` order (thesis Table 4.3).

    ``q`` (N, 8, 6) joint angles (rad), ``valid`` (N, 8) the branch reaches the
    pose, ``within_limits`` (N, 8) valid and inside the joint limits,
    ``singular`` (N, 8) at an elbow, shoulder or wrist singularity,
    ``topologies`` the eight codes. ``method`` is ``"analytic"`` (exact
    nominal-type geometry) or ``"refined"`` (analytic seeds + damped Newton).
    """

    q: NDArray[np.float64]
    valid: NDArray[np.bool_]
    within_limits: NDArray[np.bool_]
    singular: NDArray[np.bool_]
    topologies: tuple[str, ...] = TOPOLOGIES
    method: str = "analytic"

    @property
    def count(self) -> int:
        return self.q.shape[0]

    def usable(self, respect_limits: bool = True) -> NDArray[np.bool_]:
        """(N, 8) mask of the branches to use: valid, and inside the limits if asked."""
        return self.within_limits if respect_limits else self.valid


def _angle(y: NDArray[np.float64], x: NDArray[np.float64], offset: float) -> NDArray[np.float64]:
    """``atan2(y, x) - offset`` wrapped to (-pi, pi], as one arctan2 of the rotated vector."""
    if offset == 0.0:
        return np.arctan2(y, x)
    c, s = math.cos(offset), math.sin(offset)
    return np.arctan2(y * c - x * s, x * c + y * s)


def _flip(angle: NDArray[np.float64]) -> NDArray[np.float64]:
    """``angle + pi`` wrapped to [-pi, pi] for an angle in [-pi, pi]."""
    return angle - np.copysign(np.pi, angle)


def _wrap(angle: NDArray[np.float64]) -> NDArray[np.float64]:
    return angle - 2.0 * np.pi * np.floor((angle + np.pi) / (2.0 * np.pi))


CHUNK = 4096
"""Poses per block: keeps the intermediates and the output block in cache."""


def analytic_batch(geometry: NominalGeometry, rotations: NDArray[np.float64], positions: NDArray[np.float64],
                   previous: NDArray[np.float64] | None = None, seeding: bool = False,
                   limits: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
                   ) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_] | None]:
    """Branches for flange poses in the base frame: rotations (N, 3, 3), positions (N, 3).

    Returns ``q`` (N, 8, 6) with every angle in [-pi, pi], ``valid`` (N, 8),
    ``singular`` (N, 8) and, if ``limits`` (lower, upper) are given, ``within``
    (N, 8): valid and inside the limits (correct when the limits lie in
    [-pi, pi], where the principal angle is the only candidate). ``previous`` (N, 6) or (6,) gives theta1 and theta4 at
    the shoulder and wrist singularities (else 0); ``seeding`` as in
    :func:`powerball_pin.ik.analytic.solve_analytic`. The work is done in blocks
    of :data:`CHUNK` poses, each block fully vectorised.
    """
    n = rotations.shape[0]
    q = np.empty((n, 8, 6))
    valid = np.empty((n, 8), dtype=bool)
    singular = np.empty((n, 8), dtype=bool)
    within = None if limits is None else np.empty((n, 8), dtype=bool)
    checks = None if limits is None else _limit_checks(*limits)
    rows = rotations.reshape(n, 9)
    if previous is not None:
        previous = np.broadcast_to(np.asarray(previous, dtype=float), (n, 6))
    for start in range(0, n, CHUNK):
        stop = min(n, start + CHUNK)
        _analytic_block(geometry, rows[start:stop].T, positions[start:stop].T,
                        None if previous is None else previous[start:stop], seeding,
                        q[start:stop], valid[start:stop], singular[start:stop],
                        checks, None if within is None else within[start:stop])
    return q, valid, singular, within


def _limit_checks(lower: NDArray[np.float64], upper: NDArray[np.float64]) -> list[tuple[float, float] | None]:
    """Per joint (middle, half width + tolerance) of the limits, None for a joint free over the circle."""
    checks: list[tuple[float, float] | None] = []
    for low, high in zip(np.asarray(lower, float).tolist(), np.asarray(upper, float).tolist(), strict=True):
        free = low <= -np.pi and high >= np.pi
        checks.append(None if free else (0.5 * (low + high), 0.5 * (high - low) + LIMIT_TOLERANCE))
    return checks


def _inside(angle: NDArray[np.float64], check: tuple[float, float] | None) -> NDArray[np.bool_] | bool:
    if check is None:
        return True
    return np.abs(angle - check[0]) <= check[1]


def _analytic_block(geometry: NominalGeometry, r: NDArray[np.float64], p: NDArray[np.float64],
                    previous: NDArray[np.float64] | None, seeding: bool,
                    q: NDArray[np.float64], valid: NDArray[np.bool_], singular: NDArray[np.bool_],
                    checks: list[tuple[float, float] | None] | None, within: NDArray[np.bool_] | None) -> None:
    """One block: ``r`` (9, n) rotation entries row-major, ``p`` (3, n); fills q, valid, singular."""
    d1, a2, d4, d6 = geometry.d1, geometry.a2, geometry.d4, geometry.d6
    o1, o2, o3, o4, o5, o6 = geometry.theta_offsets
    n = r.shape[1]
    r00, r02, r10, r12, r20, r22 = r[0], r[2], r[3], r[5], r[6], r[8]
    wx = p[0] - d6 * r02
    wy = p[1] - d6 * r12
    wz = p[2] - d6 * r22 - d1

    # elbow (eq. 4.6): cos(beta) with beta = t3 + pi/2, elbow up beta >= 0
    distance_squared = wx * wx + wy * wy + wz * wz
    cos_beta = (distance_squared - (a2 * a2 + d4 * d4)) * (0.5 / (a2 * d4))
    abs_cos = np.abs(cos_beta)
    if seeding:  # eight distinct seeds: keep the elbow off stretched/folded
        reachable = np.ones(n, dtype=bool)
        elbow_singular = np.zeros(n, dtype=bool)
        limit = math.cos(SEED_ELBOW_MARGIN)
        np.clip(cos_beta, -limit, limit, out=cos_beta)
    else:
        reachable = abs_cos <= 1.0 + REACH_TOLERANCE
        elbow_singular = abs_cos >= 1.0 - SINGULAR_TOLERANCE
        np.clip(cos_beta, -1.0, 1.0, out=cos_beta)
    sin_beta = np.sqrt(1.0 - cos_beta * cos_beta)
    sin3 = -cos_beta  # sin t3 = -cos(beta), cos t3 = +-sin(beta)
    lateral = a2 + d4 * cos_beta  # P of subproblem 2
    inverse_square = 1.0 / np.maximum(distance_squared, 1e-300)

    # shoulder (eq. 4.7): right puts the wrist centre on -x1, left on +x1
    horizontal = np.sqrt(wx * wx + wy * wy)
    shoulder_singular = horizontal < SHOULDER_TOLERANCE
    scale = 1.0 / np.where(shoulder_singular, 1.0, horizontal)
    c1 = -wx * scale
    s1 = -wy * scale
    u = -horizontal
    if shoulder_singular.any():
        t1_previous = (previous[:, 0] if previous is not None else 0.0) + o1
        c1 = np.where(shoulder_singular, np.cos(t1_previous), c1)
        s1 = np.where(shoulder_singular, np.sin(t1_previous), s1)
        u = np.where(shoulder_singular, c1 * wx + s1 * wy, u)
    q1_right = _angle(s1, c1, o1)
    shoulders = []
    for sign in (1.0, -1.0):  # right, left: theta1 + pi flips x1
        c, s = sign * c1, sign * s1
        # M = Rz(-t1) R, rows 0 and 1 (row 2 is R's)
        shoulders.append((c * r00 + s * r10, c * r02 + s * r12, c * r10 - s * r00, c * r12 - s * r02, sign * u))
    t4_previous = None
    any_singular = elbow_singular | shoulder_singular

    for elbow, elbow_sign in ((0, 1.0), (1, -1.0)):
        cos3 = elbow_sign * sin_beta
        q3 = _angle(sin3, cos3, o3)
        inside3 = checks is not None and _inside(q3, checks[2])
        along = d4 * cos3  # Q of subproblem 2
        for shoulder, (n00, n02, m10, m12, us) in enumerate(shoulders):
            # e^{i t2} ~ (P + i Q)(u - i wz), modulus |w|^2
            x2 = lateral * us + along * wz
            y2 = along * us - lateral * wz
            q2 = _angle(y2, x2, o2)
            cos_phi = (x2 * cos3 + y2 * sin3) * inverse_square  # phi = t2 - t3
            sin_phi = (y2 * cos3 - x2 * sin3) * inverse_square
            # wrist: 4R6 = Ry(-phi) Rz(-t1) R (eq. 4.8)
            m00 = cos_phi * n00 - sin_phi * r20
            m02 = cos_phi * n02 - sin_phi * r22
            m20 = sin_phi * n00 + cos_phi * r20
            m22 = sin_phi * n02 + cos_phi * r22
            sin5 = np.sqrt(m02 * m02 + m12 * m12)
            wrist_singular = sin5 < WRIST_TOLERANCE
            inverse5 = 1.0 / np.where(wrist_singular, 1.0, sin5)
            c4 = -m02 * inverse5
            s4 = -m12 * inverse5
            if wrist_singular.any():
                if t4_previous is None:
                    t4_previous = (previous[:, 3] if previous is not None else np.zeros(n)) + o4
                c4 = np.where(wrist_singular, np.cos(t4_previous), c4)
                s4 = np.where(wrist_singular, np.sin(t4_previous), s4)
            q4 = _angle(s4, c4, o4)
            q5 = _angle(sin5, m22, o5)
            q6 = _angle(c4 * m10 - s4 * m00, m22 * (c4 * m00 + s4 * m10) + sin5 * m20, o6)
            q1 = q1_right if shoulder == 0 else _flip(q1_right)
            is_singular = any_singular | wrist_singular
            if checks is not None:
                inside123 = _inside(q1, checks[0]) & _inside(q2, checks[1]) & inside3
            for wrist in (0, 1):  # k = 4 elbow + 2 wrist + shoulder (Table 4.3 order)
                k = 4 * elbow + 2 * wrist + shoulder
                q[:, k, 0] = q1
                q[:, k, 1] = q2
                q[:, k, 2] = q3
                if wrist == 0:
                    wrist_angles = (q4, q5, q6)
                else:  # (t4 + pi, -t5, t6 + pi)
                    wrist_angles = (_flip(q4), -q5 if o5 == 0.0 else _wrap(-q5 - 2.0 * o5), _flip(q6))
                for j, angle in enumerate(wrist_angles):
                    q[:, k, 3 + j] = angle
                singular[:, k] = is_singular
                if checks is not None:
                    within[:, k] = (inside123 & _inside(wrist_angles[0], checks[3])
                                    & _inside(wrist_angles[1], checks[4]) & _inside(wrist_angles[2], checks[5]))
    valid[:] = reachable[:, None]
    if not reachable.all():
        q[~reachable] = 0.0
        if within is not None:
            within[~reachable] = False
