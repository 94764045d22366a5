"""Vectorised closed-form IK: all eight branches for N poses, no Python loop over poses.

Same equations as :mod:`powerball_pin.ik.analytic` (thesis eq. 4.4-4.9) in
NumPy over (N,) arrays, written with as few transcendental calls as
possible: the cosines and sines of theta1, theta2 - theta3 and theta4 come from
the geometry (unit vectors and complex products), and each returned angle is
one ``arctan2`` of a vector rotated by its theta offset (an exact swap at the
multiples of pi/2 of the Powerball), so it is already in (-pi, pi]. At exact
singularities the coinciding branches are all kept (each flagged
``singular``); unreachable poses have ``valid`` False and joint angles 0,
never NaN.

Layout for speed: poses are processed in blocks of :data:`CHUNK`; a block's
pose entries are first copied to contiguous (16, m) rows, every intermediate
is a contiguous (m,) or (..., m) array, the angles are written with ``out=``
into a (6, 8, m) block (joint, branch, pose) that is copied once, transposed,
into the (N, 8, 6) result, and the joint-limit flags are computed in the same
pass from the distinct angle values (theta1 has two per pose, theta2 four,
theta3 two), as the largest excess over the limits per branch.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from .analytic import (
    REACH_TOLERANCE,
    SEED_ELBOW_MARGIN,
    SHOULDER_TOLERANCE,
    SINGULAR_TOLERANCE,
    WRIST_TOLERANCE,
    KernelConstants,
    kernel_constants,
    unit_vector,
)
from .geometry import NominalGeometry
from .limits import LIMIT_TOLERANCE, MAX_ROUNDOFF_TOLERANCE


def _turn(x: NDArray[np.float64], y: NDArray[np.float64], unit: tuple[float, float]
          ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``e^{-i o} (x + i y)`` for ``unit = (cos o, sin o)``: the vector whose angle is ``atan2(y, x)
    - o``.

    At multiples of pi/2 (exact unit vectors, :func:`~powerball_pin.ik.analytic.unit_vector`) a swap
    and sign changes, no multiplications.
    """
    c, s = unit
    if s == 0.0:
        return (x, y) if c > 0.0 else (-x, -y)
    if c == 0.0:
        return (y, -x) if s > 0.0 else (-y, x)
    return x * c + y * s, y * c - x * s


def _angle(y: NDArray[np.float64], x: NDArray[np.float64], offset: float,
           out: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """``atan2(y, x) - offset`` wrapped to (-pi, pi], as one arctan2 of the rotated vector."""
    x, y = _turn(x, y, unit_vector(offset))
    return np.arctan2(y, x, out=out)


def _flip(
    angle: NDArray[np.float64], out: NDArray[np.float64] | None = None
) -> NDArray[np.float64]:
    """``angle + pi`` wrapped to [-pi, pi] for an angle in [-pi, pi]."""
    return np.subtract(angle, np.copysign(np.pi, angle), out=out)


def _wrap(angle: NDArray[np.float64]) -> NDArray[np.float64]:
    return angle - 2.0 * np.pi * np.floor((angle + np.pi) / (2.0 * np.pi))


CHUNK = 4096
"""Poses per block. Measured on the 2-core x86_64 machine (kernel alone, ns/pose): 1024: 390, 2048:
330, 4096: 285, 8192: 400, 32768: 540; below 4096 the fixed cost of the ~120 NumPy calls per block
dominates, above it the (2, 2, m) intermediates (128 KiB at 4096) no longer stay in cache and come
from fresh pages."""


def analytic_batch(
    geometry: NominalGeometry,
    rotations: NDArray[np.float64],
    positions: NDArray[np.float64],
    previous: NDArray[np.float64] | None = None,
    seeding: bool = False,
    limits: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_] | None]:
    """Branches for flange poses in the base frame, vectorised in blocks of :data:`CHUNK` poses.

    Args:
        geometry: the Powerball-type DH geometry (thesis Table 4.1 shape, any offsets).
        rotations: (N, 3, 3) flange orientations in the base frame.
        positions: (N, 3) flange positions in the base frame, m.
        previous: (N, 6) or (6,) joint angles, rad, giving theta1 and theta4 at the shoulder and
            wrist singularities (else 0).
        seeding: keep a branch just out of reach at the boundary (seeds for a calibrated model).
        limits: (lower, upper) joint limits, rad; when given ``within`` is computed (correct when
            the limits lie in [-pi, pi], where the principal angle is the only candidate).

    Returns:
        ``q`` (N, 8, 6) rad, every angle in [-pi, pi]; ``valid`` (N, 8); ``singular`` (N, 8);
        ``within`` (N, 8) valid and inside the limits within LIMIT_TOLERANCE, or None without
        ``limits``.
    """
    rotations = np.asarray(rotations, dtype=float)
    positions = np.asarray(positions, dtype=float)
    poses = np.concatenate([rotations, positions[:, :, None]], axis=2)  # (N, 3, 4): [R | p]
    q, valid, singular, within, _ = analytic_poses(
        kernel_constants(geometry), poses, previous, seeding, limits
    )
    return q, valid, singular, within


def analytic_poses(
    constants: KernelConstants,
    poses: NDArray[np.float64],
    previous: NDArray[np.float64] | None,
    seeding: bool,
    limits: tuple[NDArray[np.float64], NDArray[np.float64]] | None,
    check: Callable[[NDArray[np.float64], int], None] | None = None,
) -> tuple[
    NDArray[np.float64],
    NDArray[np.bool_],
    NDArray[np.bool_],
    NDArray[np.bool_] | None,
    NDArray[np.intp],
]:
    """:func:`analytic_batch` on poses (N, 3, 4) or (N, 4, 4) ``[R | p]`` row-major, blocked.

    Args:
        constants: the kernel constants of the geometry (:func:`~.analytic.kernel_constants`).
        poses: (N, 3, 4) or (N, 4, 4) flange poses in the base frame, m.
        previous: (N, 6) or (6,) joint angles, rad, for the free angles at singularities, or None.
        seeding: keep a branch just out of reach at the boundary (calibrated-model seeds).
        limits: (lower, upper) joint limits, rad, or None.
        check: ``check(block, start)`` validates each (16, m) block of entries (poses ``start``
            to ``start + m``) before it is solved; it raises on a bad pose.

    Returns:
        ``q``, ``valid``, ``singular``, ``within`` as :func:`analytic_batch`, and the flat indices
        into the (N * 8) branches outside the limits by more than LIMIT_TOLERANCE but at most
        MAX_ROUNDOFF_TOLERANCE (for the conditioning-aware recheck).
    """
    n = poses.shape[0]
    entries = poses.reshape(n, poses.shape[1] * poses.shape[2])
    q = np.empty((n, 8, 6))
    valid = np.empty((n, 8), dtype=bool)
    singular = np.empty((n, 8), dtype=bool)
    within = None if limits is None else np.empty((n, 8), dtype=bool)
    checks = None if limits is None else _limit_checks(*limits)
    if previous is not None:
        previous = np.broadcast_to(np.asarray(previous, dtype=float), (n, 6))
    size = min(n, CHUNK)
    angles = np.empty((8, 6, size))
    rows = np.empty((entries.shape[1], size))
    near = []
    for start in range(0, n, CHUNK):
        stop = min(n, start + CHUNK)
        m = stop - start
        if m == size:
            block, out = rows, angles
        else:
            block, out = np.empty((entries.shape[1], m)), np.empty((8, 6, m))
        np.copyto(block, entries[start:stop].T)  # (12 or 16, m), one contiguous row per entry
        if check is not None:
            check(block, start)
        reachable, singular8, within8, near8 = _analytic_block(
            constants,
            block,
            None if previous is None else previous[start:stop],
            seeding,
            checks,
            out,
        )
        np.copyto(q[start:stop].reshape(m, 48), out.reshape(48, m).T)
        np.copyto(singular[start:stop], singular8.T)
        if within is not None:
            assert within8 is not None
            np.copyto(within[start:stop], within8.T)
            if near8 is not None:
                pose, branch = np.nonzero(near8.T)
                near.append((start + pose) * 8 + branch)
        if reachable is None:
            valid[start:stop] = True
        else:
            valid[start:stop] = reachable[:, None]
            if not reachable.all():
                q[start:stop][~reachable] = 0.0
                singular[start:stop][~reachable] = False  # a pose out of reach has no branch
                if within is not None:
                    within[start:stop][~reachable] = False
    recheck = np.concatenate(near) if near else np.empty(0, dtype=np.intp)
    if recheck.size:
        recheck = recheck[valid.reshape(-1)[recheck]]
    return q, valid, singular, within, recheck


def _limit_checks(
    lower: NDArray[np.float64], upper: NDArray[np.float64]
) -> list[tuple[float, float] | None]:
    """Per joint (middle, half width) of the limits, None for a joint free over the circle."""
    checks: list[tuple[float, float] | None] = []
    for low, high in zip(
        np.asarray(lower, float).tolist(), np.asarray(upper, float).tolist(), strict=True
    ):
        free = low <= -np.pi and high >= np.pi
        checks.append(None if free else (0.5 * (low + high), 0.5 * (high - low)))
    return checks


def _excess(
    angle: NDArray[np.float64], check: tuple[float, float] | None
) -> NDArray[np.float64] | None:
    """``max(lower - angle, angle - upper)`` = ``|angle - middle| - half width`` (<= 0 inside), None
    if free."""
    if check is None:
        return None
    middle, half = check
    excess = np.abs(angle - middle) if middle != 0.0 else np.abs(angle)
    excess -= half
    return excess


def _largest(
    a: NDArray[np.float64] | None, b: NDArray[np.float64] | None
) -> NDArray[np.float64] | None:
    if a is None:
        return b
    return a if b is None else np.maximum(a, b)


def _shoulder(c: KernelConstants, rows: NDArray[np.float64], wx: NDArray[np.float64],
              wy: NDArray[np.float64], horizontal_squared: NDArray[np.float64],
              previous: NDArray[np.float64] | None, grid: NDArray[np.float64]) -> tuple:
    """Eq. 4.7 over a block: theta1 of both shoulders into ``grid`` (rad), the shoulder-singular
    mask (wrist centre on axis 1: theta1 from ``previous``), and, as (shoulder, m) arrays, the
    signed horizontal distance u (m) and rows 0 and 1 of ``M = Rz(-t1) R`` (the left
    shoulder, t1 + pi, negates them)."""
    r00, r02, r10, r12 = (rows[i] for i in (0, 2, 4, 6))
    m = rows.shape[1]
    horizontal = np.sqrt(horizontal_squared)
    shoulder_singular = horizontal < SHOULDER_TOLERANCE
    scale = np.maximum(horizontal, 1e-300)
    np.divide(-1.0, scale, out=scale)
    c1 = wx * scale
    s1 = wy * scale
    u = np.negative(horizontal)
    if shoulder_singular.any():
        t1_previous = (previous[:, 0] if previous is not None else 0.0) + c.o1
        c1 = np.where(shoulder_singular, np.cos(t1_previous), c1)
        s1 = np.where(shoulder_singular, np.sin(t1_previous), s1)
        u = np.where(shoulder_singular, c1 * wx + s1 * wy, u)
    x, y = _turn(c1, s1, c.unit1)
    q1 = np.arctan2(y, x)
    grid[:, :, 0, 0] = q1
    grid[:, :, 1, 0] = _flip(q1)
    # M = Rz(-t1) R, rows 0 and 1 (row 2 is R's), as (shoulder, m): the left shoulder (t1 + pi)
    # negates them
    n00, n02, m10, m12, signed_u = (np.empty((2, m)) for _ in range(5))
    np.multiply(c1, r00, out=n00[0])
    n00[0] += s1 * r10
    np.multiply(c1, r02, out=n02[0])
    n02[0] += s1 * r12
    np.multiply(c1, r10, out=m10[0])
    m10[0] -= s1 * r00
    np.multiply(c1, r12, out=m12[0])
    m12[0] -= s1 * r02
    signed_u[0] = u
    for rows_of_m in (n00, n02, m10, m12, signed_u):
        np.negative(rows_of_m[0], out=rows_of_m[1])

    return shoulder_singular, n00, n02, m10, m12, signed_u


def _elbow(wx: NDArray[np.float64], wy: NDArray[np.float64], wz: NDArray[np.float64],
           c: KernelConstants, seeding: bool) -> tuple:
    """Eq. 4.6 over a block: the squared horizontal wrist-centre distance (m^2), cos(beta)
    (clipped; snapped to +-1 at a stretched or folded elbow), cos t3 of both elbows (2, 1, m),
    1 / |w|^2 (1/m^2), P of subproblem 2 (m), and the reachable and elbow-singular masks (None
    when seeding: the elbow is kept off the singularity)."""
    lengths_squared, half_inverse = c.lengths_squared, c.half_inverse
    m = wx.shape[0]
    horizontal_squared = wx * wx
    horizontal_squared += wy * wy
    distance_squared = wz * wz
    distance_squared += horizontal_squared
    cos_beta = distance_squared - lengths_squared
    cos_beta *= half_inverse
    if seeding:  # eight distinct seeds: keep the elbow off stretched/folded
        reachable = None
        elbow_singular = None
        limit = math.cos(SEED_ELBOW_MARGIN)
        np.clip(cos_beta, -limit, limit, out=cos_beta)
    else:
        abs_cos = np.abs(cos_beta)
        reachable = abs_cos <= 1.0 + REACH_TOLERANCE
        elbow_singular = abs_cos >= 1.0 - SINGULAR_TOLERANCE
        np.clip(cos_beta, -1.0, 1.0, out=cos_beta)
        if elbow_singular.any():  # stretched or folded: beta snapped to 0 or pi, as the kernel does
            np.copyto(cos_beta, np.sign(cos_beta), where=elbow_singular)
    cos3 = np.empty((2, 1, m))  # cos t3 = +-sin(beta) (elbow up, down); sin t3 = -cos(beta)
    np.multiply(cos_beta, cos_beta, out=cos3[0, 0])
    np.subtract(1.0, cos3[0, 0], out=cos3[0, 0])
    np.sqrt(cos3[0, 0], out=cos3[0, 0])
    np.negative(cos3[0, 0], out=cos3[1, 0])
    inverse_square = np.maximum(distance_squared, 1e-300)
    np.divide(1.0, inverse_square, out=inverse_square)
    lateral = c.d4 * cos_beta  # P of subproblem 2
    lateral += c.a2
    return (horizontal_squared, cos_beta, cos3, inverse_square, lateral, reachable,
            elbow_singular)


def _limit_masks(grid: NDArray[np.float64], checks: list[tuple[float, float] | None],
                 m: int) -> tuple[NDArray[np.bool_], NDArray[np.bool_] | None]:
    """``within`` (8, m) and ``near`` (8, m, just outside by round-off, or None) from the largest
    excess (rad) over the limits per branch, from the distinct values of each joint."""
    excess = _largest(
        _excess(grid[:, 0, :, 1], checks[1]), _excess(grid[0, 0, :, 0], checks[0])
    )  # (2, 2, m)
    excess3 = _excess(grid[:, 0, 0, 2], checks[2])
    excess = _largest(excess, None if excess3 is None else excess3[:, None])
    excess = None if excess is None else excess[:, None]  # (elbow, 1, shoulder, m)
    for j in (3, 4, 5):
        excess = _largest(excess, _excess(grid[:, :, :, j], checks[j]))
    if excess is None:  # no limits at all
        return np.ones((8, m), dtype=bool), None
    excess = np.broadcast_to(excess, (2, 2, 2, m)).reshape(8, m)
    within = excess <= LIMIT_TOLERANCE
    loose = excess <= MAX_ROUNDOFF_TOLERANCE
    near = None
    if np.count_nonzero(loose) != np.count_nonzero(within):
        near = loose & ~within
    return within, near


def _wrist_down(down: NDArray[np.float64], q4: NDArray[np.float64], q5: NDArray[np.float64],
                q6: NDArray[np.float64], o5: float) -> None:
    """The wrist-down branches from the wrist-up ones: (t4 + pi, -t5, t6 + pi), in place (rad)."""
    _flip(q4, out=down[:, :, 3])
    if o5 == 0.0:
        np.negative(q5, out=down[:, :, 4])
    else:
        down[:, :, 4] = _wrap(-q5 - 2.0 * o5)
    _flip(q6, out=down[:, :, 5])


def _wrist_singular(wrist_singular, previous, o4: float, o6: float, q4, q6, m00, m10, m20,
                    m22, sin5) -> None:
    """At a wrist singularity (sin t5 ~ 0): theta4 from ``previous`` (or 0), theta6 solved for
    the same flange, written into ``q4`` and ``q6`` (rad) in place."""
    if not wrist_singular.any():
        return
    elbow, shoulder, pose = np.nonzero(wrist_singular)
    t4 = (previous[pose, 3] if previous is not None else np.zeros(pose.size)) + o4
    c4, s4 = np.cos(t4), np.sin(t4)
    q4[elbow, shoulder, pose] = _angle(s4, c4, o4)
    a, b = m00[elbow, shoulder, pose], m10[shoulder, pose]
    q6[elbow, shoulder, pose] = _angle(
        c4 * b - s4 * a,
        m22[elbow, shoulder, pose] * (c4 * a + s4 * b)
        + sin5[elbow, shoulder, pose] * m20[elbow, shoulder, pose],
        o6,
    )


def _analytic_block(
    c: KernelConstants,
    rows: NDArray[np.float64],
    previous: NDArray[np.float64] | None,
    seeding: bool,
    checks: list[tuple[float, float] | None] | None,
    out: NDArray[np.float64],
) -> tuple[
    NDArray[np.bool_] | None, NDArray[np.bool_], NDArray[np.bool_] | None, NDArray[np.bool_] | None
]:
    """One block: ``rows`` (12 or 16, m) pose entries row-major, each row contiguous; fills ``out``
    (8, 6, m).

    The four shoulder/elbow combinations are computed together as (elbow, shoulder, m) arrays
    (broadcasting (2, 1, m) elbow and (2, m) shoulder factors), so each step is one NumPy call.
    Returns ``reachable`` (m,) (None when seeding: all), ``singular`` (8, m), and with ``checks``
    ``within`` (8, m) and ``near`` (8, m) (just outside, to recheck; None if there is none).
    """
    d1, d6, d4 = c.d1, c.d6, c.d4
    unit2, unit3, o4, o5, o6 = c.unit2, c.unit3, c.o4, c.o5, c.o6
    m = rows.shape[1]
    grid = out.reshape(
        2, 2, 2, 6, m
    )  # elbow, wrist, shoulder, joint, pose (k = 4 elbow + 2 wrist + shoulder)
    r02, px, r12, py, r20, r22, pz = (rows[i] for i in (2, 3, 6, 7, 8, 10, 11))
    wx = d6 * r02
    np.subtract(px, wx, out=wx)
    wy = d6 * r12
    np.subtract(py, wy, out=wy)
    wz = d6 * r22
    np.subtract(pz, wz, out=wz)
    wz -= d1

    # elbow (eq. 4.6): cos(beta) with beta = t3 + pi/2, elbow up beta >= 0
    horizontal_squared, cos_beta, cos3, inverse_square, lateral, reachable, elbow_singular = (
        _elbow(wx, wy, wz, c, seeding))

    # shoulder (eq. 4.7): right puts the wrist centre on -x1, left on +x1
    shoulder_singular, n00, n02, m10, m12, signed_u = _shoulder(
        c, rows, wx, wy, horizontal_squared, previous, grid)
    minus_m12 = m12[::-1]

    # theta3 per elbow; theta2 and phi = t2 - t3 for the four combinations (elbow, shoulder, m)
    x, y = _turn(cos3, np.negative(cos_beta), unit3)
    grid[:, :, :, 2] = np.arctan2(y, x)[:, None]
    # (P + iQ) e^{-i o2} with Q = d4 cos t3: theta2 - o2 straight from arctan2; e^{i (o2 - t3)} /
    # |w|^2 gives phi
    p2, q2 = _turn(lateral, d4 * cos3, unit2)
    e_cos, e_sin = _turn(cos3, cos_beta, (unit2[0], -unit2[1]))
    e_cos = e_cos * inverse_square
    e_sin = e_sin * inverse_square
    # e^{i (t2 - o2)} ~ (P' + i Q')(+-u - i wz), modulus |w|^2
    x2 = np.multiply(p2, signed_u, out=np.empty((2, 2, m)))  # (p2, q2 are (2, 1, m) or (m,))
    x2 += q2 * wz
    y2 = np.multiply(q2, signed_u, out=np.empty((2, 2, m)))
    y2 -= p2 * wz
    np.arctan2(y2, x2, out=grid[:, 0, :, 1])
    grid[:, 1, :, 1] = grid[:, 0, :, 1]
    cos_phi = x2 * e_cos
    cos_phi -= y2 * e_sin
    sin_phi = x2 * e_sin
    sin_phi += y2 * e_cos

    # wrist: 4R6 = Ry(-phi) Rz(-t1) R (eq. 4.8); minus_m02 = -m02
    m00 = cos_phi * n00
    m00 -= sin_phi * r20
    minus_m02 = sin_phi * r22
    minus_m02 -= cos_phi * n02
    m20 = sin_phi * n00
    m20 += cos_phi * r20
    m22 = sin_phi * n02
    m22 += cos_phi * r22
    sin5_squared = minus_m02 * minus_m02
    sin5_squared += m12 * m12
    sin5 = np.sqrt(sin5_squared)
    # t4 = atan2(-m12, -m02); t6 from Rz(t6) = Ry(t5) Rz(-t4) M, its arguments scaled by sin5 > 0
    y6 = m12 * m00
    y6 += minus_m02 * m10
    x6 = minus_m02 * m00
    x6 -= m12 * m10
    x6 *= m22
    x6 += sin5_squared * m20
    up = grid[:, 0]  # (elbow, shoulder, joint, m), wrist up
    q4 = _angle(minus_m12, minus_m02, o4, out=up[:, :, 3])
    q5 = _angle(sin5, m22, o5, out=up[:, :, 4])
    q6 = _angle(y6, x6, o6, out=up[:, :, 5])
    wrist_singular = sin5 < WRIST_TOLERANCE
    _wrist_singular(wrist_singular, previous, o4, o6, q4, q6, m00, m10, m20, m22, sin5)
    singular = np.empty((8, m), dtype=bool)
    flags = singular.reshape(2, 2, 2, m)
    flags[:, 0] = any_singular(elbow_singular, shoulder_singular)
    if wrist_singular.any():
        flags[:, 0] |= wrist_singular
    flags[:, 1] = flags[:, 0]
    _wrist_down(grid[:, 1], q4, q5, q6, o5)

    if checks is None:
        return reachable, singular, None, None
    within, near = _limit_masks(grid, checks, m)
    return reachable, singular, within, near


def any_singular(elbow: NDArray[np.bool_] | None, shoulder: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Branches singular at the elbow or the shoulder.

    Args:
        elbow: (N, 8) elbow-singular mask, or None when no elbow singularity was found.
        shoulder: (N, 8) shoulder-singular mask.

    Returns:
        ``elbow | shoulder`` (``shoulder`` itself when ``elbow`` is None).
    """
    return shoulder if elbow is None else elbow | shoulder
