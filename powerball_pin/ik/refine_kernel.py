"""The compiled damped-Newton kernel of the refiner: every seed of a DH chain to its target pose.

One seed at a time, in scalar loops (compiled by :func:`powerball_pin.compiled.kernel`; without
Numba the same source runs interpreted). The chain (metres, radians), as
:mod:`powerball_pin.model.dh_kinematics`::

    F_0 = T_base,   F_i = F_{i-1} Rz(q_i + o_i) Tz(d_i) Tx(a_i) Rx(alpha_i) Ry(beta_i),
    T(q) = F_6 T_tool

(Hayati's ``Ry(beta)`` only where beta is not 0). Joint i turns about ``z_{i-1}`` (the z column of
``F_{i-1}``) through its origin ``o_{i-1}``; the geometric Jacobian column is
``J_i = [z_{i-1} x (p - o_{i-1}); z_{i-1}]`` (world frame), the error
``e = [p_target - p; log(R_target R^T)]`` (m, rad). The step is Newton's, ``dq = J^-1 e``, where J
is well conditioned against the damping (by 3x3 blocks and the Schur complement, or where a block
is badly conditioned by LU with partial pivoting), else Levenberg-Marquardt's

    dq = (J^T J + lambda I)^-1 J^T e,    lambda = DAMPING |e|^2 + 1e-14

(Cholesky; the 6x6 arithmetic is :mod:`powerball_pin.ik.refine_linalg`); at most ``MAX_STEP``
rad on any joint, halved while ``|e|^2`` grows (at most ``HALVINGS`` times). While the joints
moved less than ``CHORD_DRIFT`` since the last factorisation, it is reused (a chord step).
Convergence is quadratic: a 5 mrad seed error is ~1e-5, ~1e-10, ~1e-15 after three steps (the
third a chord step). Joint cosines and sines are computed for the seed (:func:`cos_sin`) and then
turned by each step (:func:`turn`). A seed stops, unconverged, at non-finite values or after
``stall_iterations`` steps in a row that kept more than ``STALL_RATIO`` of ``|e|^2`` (a
least-squares minimum short of the target).

The smallest singular value of J at the final point: the lower bound
``|det J| / |J|_F^5 <= sigma_min``, and where that is below 1e-6 the exact value by
one-sided Jacobi (Hestenes) rotations, accurate to round-off relative to |J|.
Seeds of one target form a group of ``group`` consecutive rows; with ``merge_tolerance > 0`` a
converged seed whose angles agree within it (every joint, modulo 2 pi) with an earlier distinct
converged seed of its group is marked as merged into that one.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..compiled import kernel
from .refine_linalg import (
    damped_step,
    lu_solve,
    newton_factor,
    schur_factor,
    schur_solve,
    smallest_singular_value,
)

DAMPING = 1e-3
MAX_STEP = 0.3
"""Largest change (rad) of any joint in one step."""
HALVINGS = 6
"""A step that increases the error is halved up to this many times (then taken anyway)."""
STALL_RATIO = 0.25
CHORD_DRIFT = 1e-4
"""While the joints moved less than this (rad) since the last factorisation of J, the next step
reuses it (chord step: J changed by ~that fraction, so the error still shrinks by ~that factor per
step); a chord step that keeps more than STALL_RATIO of the squared error forces a new one."""
TWO_PI = 2.0 * math.pi
POSITION, ROTATION, SIGMA = 6, 7, 8
"""Columns of ``values`` after q (0-5); the layout :class:`powerball_pin.ik.refine.Refinement`
reads (its module repeats these numbers, so that it need not import this one, nor Numba)."""
ITERATIONS, CONVERGED, MERGED = 0, 1, 2
"""Columns of ``counts``."""



@kernel
def evaluate(frames, rows, tool, cosines, sines, target, axes, origins, error):
    """FK at the cosines and sines (6,) of ``theta_i = q_i + o_i``: joint axes and origins (6, 3)
    into ``axes`` and ``origins``, the pose error ``[p_t - p; log(R_t R^T)]`` (6,) against
    ``target`` (4, 4) into ``error`` (so the tool point is ``p = p_t - error[:3]``); returns
    ``|error|^2`` (m^2 + rad^2). ``frames`` = (T_base, T_tool) (``tool`` False: T_tool is the
    identity, skipped), ``rows`` (6, 6) per joint ``(d, a, cos alpha, sin alpha, cos beta,
    sin beta)``. Each joint on the frame's columns
    (x, y, z, p), as :mod:`powerball_pin.model.dh_kinematics`::

        x' = c x + s y,  w = c y - s x,  p' = p + d z + a x',  y' = ca w + sa z,  z' = ca z - sa w
        (beta: x'' = cb x' - sb z', z'' = sb x' + cb z')

    Args:
        frames: (2, 4, 4) ``(T_base, T_tool)`` (metres).
        rows: (6, 6) the DH rows.
        tool: whether T_tool is not the identity.
        cosines: (6,) ``cos(theta_i)``.
        sines: (6,) ``sin(theta_i)``.
        target: (4, 4) target pose.
        axes: (6, 3) out: joint axes z_{i-1} (world).
        origins: (6, 3) out: their origins (m).
        error: (6,) out: the pose error (m, rad).

    Returns:
        ``|error|^2``.
    """
    r00, r01, r02, px = frames[0, 0, 0], frames[0, 0, 1], frames[0, 0, 2], frames[0, 0, 3]
    r10, r11, r12, py = frames[0, 1, 0], frames[0, 1, 1], frames[0, 1, 2], frames[0, 1, 3]
    r20, r21, r22, pz = frames[0, 2, 0], frames[0, 2, 1], frames[0, 2, 2], frames[0, 2, 3]
    for i in range(6):
        axes[i, 0], axes[i, 1], axes[i, 2] = r02, r12, r22
        origins[i, 0], origins[i, 1], origins[i, 2] = px, py, pz
        c, s = cosines[i], sines[i]
        d, a, ca, sa = rows[i, 0], rows[i, 1], rows[i, 2], rows[i, 3]
        cb, sb = rows[i, 4], rows[i, 5]
        x0, x1, x2 = c * r00 + s * r01, c * r10 + s * r11, c * r20 + s * r21
        w0, w1, w2 = c * r01 - s * r00, c * r11 - s * r10, c * r21 - s * r20
        px += d * r02 + a * x0
        py += d * r12 + a * x1
        pz += d * r22 + a * x2
        r01, r11, r21 = ca * w0 + sa * r02, ca * w1 + sa * r12, ca * w2 + sa * r22
        r02, r12, r22 = ca * r02 - sa * w0, ca * r12 - sa * w1, ca * r22 - sa * w2
        if sb != 0.0:
            x0, r02 = cb * x0 - sb * r02, sb * x0 + cb * r02
            x1, r12 = cb * x1 - sb * r12, sb * x1 + cb * r12
            x2, r22 = cb * x2 - sb * r22, sb * x2 + cb * r22
        r00, r10, r20 = x0, x1, x2
    if tool:  # p += R p_tool, R = R R_tool
        m = frames[1]
        px += r00 * m[0, 3] + r01 * m[1, 3] + r02 * m[2, 3]
        py += r10 * m[0, 3] + r11 * m[1, 3] + r12 * m[2, 3]
        pz += r20 * m[0, 3] + r21 * m[1, 3] + r22 * m[2, 3]
        a0 = r00 * m[0, 0] + r01 * m[1, 0] + r02 * m[2, 0]
        a1 = r00 * m[0, 1] + r01 * m[1, 1] + r02 * m[2, 1]
        r02 = r00 * m[0, 2] + r01 * m[1, 2] + r02 * m[2, 2]
        r00, r01 = a0, a1
        a0 = r10 * m[0, 0] + r11 * m[1, 0] + r12 * m[2, 0]
        a1 = r10 * m[0, 1] + r11 * m[1, 1] + r12 * m[2, 1]
        r12 = r10 * m[0, 2] + r11 * m[1, 2] + r12 * m[2, 2]
        r10, r11 = a0, a1
        a0 = r20 * m[0, 0] + r21 * m[1, 0] + r22 * m[2, 0]
        a1 = r20 * m[0, 1] + r21 * m[1, 1] + r22 * m[2, 1]
        r22 = r20 * m[0, 2] + r21 * m[1, 2] + r22 * m[2, 2]
        r20, r21 = a0, a1
    error[0], error[1], error[2] = target[0, 3] - px, target[1, 3] - py, target[2, 3] - pz
    # M = R_t R^T: M_ij = (row i of R_t) . (row j of R)
    t = target
    m00 = t[0, 0] * r00 + t[0, 1] * r01 + t[0, 2] * r02
    m11 = t[1, 0] * r10 + t[1, 1] * r11 + t[1, 2] * r12
    m22 = t[2, 0] * r20 + t[2, 1] * r21 + t[2, 2] * r22
    m01 = t[0, 0] * r10 + t[0, 1] * r11 + t[0, 2] * r12
    m10 = t[1, 0] * r00 + t[1, 1] * r01 + t[1, 2] * r02
    m02 = t[0, 0] * r20 + t[0, 1] * r21 + t[0, 2] * r22
    m20 = t[2, 0] * r00 + t[2, 1] * r01 + t[2, 2] * r02
    m12 = t[1, 0] * r20 + t[1, 1] * r21 + t[1, 2] * r22
    m21 = t[2, 0] * r10 + t[2, 1] * r11 + t[2, 2] * r12
    rotation_vector(m00, m01, m02, m10, m11, m12, m20, m21, m22, error)
    return (error[0] * error[0] + error[1] * error[1] + error[2] * error[2]
            + error[3] * error[3] + error[4] * error[4] + error[5] * error[5])


@kernel
def rotation_vector(m00, m01, m02, m10, m11, m12, m20, m21, m22, out):
    """Axis-angle vector (log map of SO(3)) of the rotation M into ``out[3:6]``, any angle to pi.

    ``2 sin(angle) u = (m21 - m12, m02 - m20, m10 - m01)``, ``2 cos(angle) = trace - 1``; below
    sin^2 = 1e-4 (and cos > 0) ``angle / sin(angle)`` by its series to s^8 (no atan2); near pi
    (cos < 0, sin small) the axis from the symmetric part
    ``(M + M^T) / 2 - cos I = (1 - cos) u u^T`` (its largest column), its sign from the skew part.

    Args:
        m00: entry (0, 0) of M.
        m01: entry (0, 1) of M.
        m02: entry (0, 2) of M.
        m10: entry (1, 0) of M.
        m11: entry (1, 1) of M.
        m12: entry (1, 2) of M.
        m20: entry (2, 0) of M.
        m21: entry (2, 1) of M.
        m22: entry (2, 2) of M.
        out: (6,) out: the vector in ``out[3:6]`` (rad).
    """
    w0, w1, w2 = m21 - m12, m02 - m20, m10 - m01
    squared = 0.25 * (w0 * w0 + w1 * w1 + w2 * w2)  # sin^2(angle)
    cosine = 0.5 * (m00 + m11 + m22 - 1.0)
    if cosine > 0.0 and squared < 1e-4:  # angle / sin(angle) = 1 + s^2/6 + 3 s^4/40 + ...
        factor = 0.5 * (1.0 + squared * (1.0 / 6.0 + squared * (3.0 / 40.0 + squared * (
            5.0 / 112.0 + squared * (35.0 / 1152.0)))))
        out[3], out[4], out[5] = factor * w0, factor * w1, factor * w2
        return
    sine = math.sqrt(squared)
    angle = math.atan2(sine, cosine)
    if cosine > 0.0 or sine > 1e-4:
        factor = angle / (2.0 * sine)
        out[3], out[4], out[5] = factor * w0, factor * w1, factor * w2
        return
    s00, s11, s22 = m00 - cosine, m11 - cosine, m22 - cosine
    s01, s02, s12 = 0.5 * (m01 + m10), 0.5 * (m02 + m20), 0.5 * (m12 + m21)
    if s00 >= s11 and s00 >= s22:
        u0, u1, u2 = s00, s01, s02
    elif s11 >= s22:
        u0, u1, u2 = s01, s11, s12
    else:
        u0, u1, u2 = s02, s12, s22
    norm = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    if u0 * w0 + u1 * w1 + u2 * w2 < 0.0:
        norm = -norm
    scale = angle / norm
    out[3], out[4], out[5] = scale * u0, scale * u1, scale * u2


@kernel
def jacobian(axes, origins, point, out):
    """Geometric Jacobian J (6, 6) into ``out``: column i ``[z_i x (p - o_i); z_i]`` (world).

    Args:
        axes: (6, 3) joint axes (world).
        origins: (6, 3) their origins (m).
        point: (3,) the tool point p (m).
        out: (6, 6) out: J (rows v in m/rad, omega).
    """
    for i in range(6):
        z0, z1, z2 = axes[i, 0], axes[i, 1], axes[i, 2]
        l0, l1, l2 = point[0] - origins[i, 0], point[1] - origins[i, 1], point[2] - origins[i, 2]
        out[0, i] = z1 * l2 - z2 * l1
        out[1, i] = z2 * l0 - z0 * l2
        out[2, i] = z0 * l1 - z1 * l0
        out[3, i], out[4, i], out[5, i] = z0, z1, z2


@kernel
def turn(cosines, sines, step, cosines_out, sines_out):
    """Cosines and sines of ``theta_i + step_i`` from those of ``theta_i`` (|step_i| <= MAX_STEP):
    ``cos(t + h) = cos t cos h - sin t sin h`` with the Taylor series of ``cos h``, ``sin h``
    (to ``h^14`` for |h| <= 0.3, remainder below 1e-20; fewer terms for smaller steps), instead of
    two libm calls per joint.

    Args:
        cosines: (6,) ``cos(theta_i)``.
        sines: (6,) ``sin(theta_i)``.
        step: (6,) h (rad).
        cosines_out: (6,) out: ``cos(theta_i + h_i)``.
        sines_out: (6,) out: ``sin(theta_i + h_i)``.
    """
    for i in range(6):
        h = step[i]
        x = h * h
        if x < 1e-8:  # |h| < 1e-4: remainders h^5 / 120, h^6 / 720 below 1e-22
            sin_h = h * (1.0 - x * (1.0 / 6.0))
            cos_h = 1.0 + x * (-0.5 + x * (1.0 / 24.0))
        elif x < 4e-4:  # |h| < 0.02: remainders h^9 / 9!, h^10 / 10! below 1e-21
            sin_h = h * (1.0 + x * (-1.0 / 6.0 + x * (1.0 / 120.0 + x * (-1.0 / 5040.0))))
            cos_h = 1.0 + x * (-0.5 + x * (1.0 / 24.0 + x * (-1.0 / 720.0 + x * (1.0 / 40320.0))))
        else:
            sin_h = h * (1.0 + x * (-1.0 / 6.0 + x * (1.0 / 120.0 + x * (-1.0 / 5040.0 + x * (
                1.0 / 362880.0 + x * (-1.0 / 39916800.0 + x * (1.0 / 6227020800.0)))))))
            cos_h = 1.0 + x * (-0.5 + x * (1.0 / 24.0 + x * (-1.0 / 720.0 + x * (
                1.0 / 40320.0 + x * (-1.0 / 3628800.0 + x * (1.0 / 479001600.0 + x * (
                    -1.0 / 87178291200.0)))))))
        c, s = cosines[i], sines[i]
        cosines_out[i] = c * cos_h - s * sin_h
        sines_out[i] = s * cos_h + c * sin_h


@kernel
def cos_sin(x):
    """``(cos x, sin x)`` (rad) to about 1 ulp, without libm for |x| < 1e5: ``x = k pi/2 + r`` with
    ``|r| <= pi/4`` (Cody-Waite: pi/2 in two parts, exact products for small k), the Taylor series
    of ``cos r`` to r^16 and ``sin r`` to r^17 (remainders below 1e-17), then the quadrant ``k``.

    Args:
        x: the angle (rad).

    Returns:
        ``(cos x, sin x)``.
    """
    if not abs(x) < 1e5:  # NaN and infinite angles give NaN (interpreted math.cos would raise)
        return (math.cos(x), math.sin(x)) if math.isfinite(x) else (math.nan, math.nan)
    k = np.rint(x * (2.0 / math.pi))
    r = (x - k * 1.57079632673412561417e00) - k * 6.07710050650619224932e-11
    y = r * r
    sine = r * (1.0 + y * (-1.0 / 6.0 + y * (1.0 / 120.0 + y * (-1.0 / 5040.0 + y * (
        1.0 / 362880.0 + y * (-1.0 / 39916800.0 + y * (1.0 / 6227020800.0 + y * (
            -1.0 / 1307674368000.0 + y * (1.0 / 355687428096000.0)))))))))
    cosine = 1.0 + y * (-0.5 + y * (1.0 / 24.0 + y * (-1.0 / 720.0 + y * (1.0 / 40320.0 + y * (
        -1.0 / 3628800.0 + y * (1.0 / 479001600.0 + y * (-1.0 / 87178291200.0 + y * (
            1.0 / 20922789888000.0))))))))
    quadrant = int(k) & 3
    if quadrant == 0:
        return cosine, sine
    if quadrant == 1:
        return -sine, cosine
    if quadrant == 2:
        return -cosine, -sine
    return sine, -cosine


@kernel
def refine_seeds(frames, rows, offsets, targets, seeds, group, position_tolerance,
                 rotation_tolerance, merge_tolerance, max_iterations, stall_iterations, values,
                 counts):
    """Refine every seed (M, 6) to ``targets[m // group]`` (T, 4, 4); see the module.

    Writes ``values`` (M, 9) (q in [-pi, pi], position error, rotation error, sigma_min; errors
    infinite where not finite) and ``counts`` (M, 3) (iterations, converged, merged into).

    Args:
        frames: (2, 4, 4) ``(T_base, T_tool)`` (metres).
        rows: (6, 6) per joint ``(d, a, cos alpha, sin alpha, cos beta, sin beta)``.
        offsets: (6,) theta offsets (rad).
        targets: (T, 4, 4) target poses.
        seeds: (M, 6) joint angles (rad), read only.
        group: seeds per target (M / T).
        position_tolerance: converged below this (m) ...
        rotation_tolerance: ... and this (rad).
        merge_tolerance: rad; 0: no merging.
        max_iterations: Newton steps at most.
        stall_iterations: consecutive non-contracting steps before a seed stops.
        values: (M, 9) out.
        counts: (M, 3) int out.
    """
    axes, origins = np.empty((6, 3)), np.empty((6, 3))
    error, trial_error = np.empty(6), np.empty(6)
    matrix, work = np.empty((6, 6)), np.empty((6, 6))
    pivots = np.empty(6, dtype=np.intp)
    q, start, step, point = np.empty(6), np.empty(6), np.empty(6), np.empty(3)
    cosines, sines = np.empty(6), np.empty(6)
    trial_cosines, trial_sines = np.empty(6), np.empty(6)
    tool = False
    for i in range(4):
        for k in range(4):
            tool = tool or frames[1, i, k] != (1.0 if i == k else 0.0)
    for m in range(seeds.shape[0]):
        target = targets[m // group]
        for i in range(6):
            q[i] = seeds[m, i]
            cosines[i], sines[i] = cos_sin(q[i] + offsets[i])
        squared = evaluate(frames, rows, tool, cosines, sines, target, axes, origins, error)
        stalled = converged = iteration = 0
        position = rotation = math.inf
        drift = math.inf  # joint motion (rad) since the factors in work (of J at a point)
        determinant, damping, schur = 0.0, 0.0, False
        while True:
            position = math.sqrt(error[0] * error[0] + error[1] * error[1] + error[2] * error[2])
            rotation = math.sqrt(error[3] * error[3] + error[4] * error[4] + error[5] * error[5])
            if position < position_tolerance and rotation < rotation_tolerance:
                converged = 1
                break
            if not (math.isfinite(squared) and stalled < stall_iterations
                    and iteration < max_iterations):
                break
            iteration += 1
            chord = drift < CHORD_DRIFT  # J moved by ~drift: its factors still contract
            if not chord:
                for i in range(3):
                    point[i] = target[i, 3] - error[i]
                jacobian(axes, origins, point, matrix)
                damping = DAMPING * squared + 1e-14
                determinant = schur_factor(matrix, damping, work)
                schur = determinant != 0.0
                if not schur:
                    determinant = newton_factor(matrix, damping, work, pivots)
                drift = 0.0 if determinant != 0.0 else math.inf
            if drift == math.inf:
                while not damped_step(matrix, error, damping, work, step):
                    damping = 1e-6 * (1.0 + damping) if damping < 1e-6 else 10.0 * damping
            elif schur:
                schur_solve(matrix, work, error, step)
            else:
                lu_solve(work, pivots, error, step)
            largest = 0.0
            for i in range(6):
                largest = max(largest, abs(step[i]))
            scale = MAX_STEP / largest if largest > MAX_STEP else 1.0
            for i in range(6):
                start[i] = q[i]
                step[i] *= scale
            trial = math.inf
            for halving in range(HALVINGS + 1):
                turn(cosines, sines, step, trial_cosines, trial_sines)
                trial = evaluate(frames, rows, tool, trial_cosines, trial_sines, target, axes,
                                 origins, trial_error)
                if not trial > squared or halving == HALVINGS:
                    break  # the last halved step is taken anyway: q and its cosines agree
                for i in range(6):
                    step[i] *= 0.5
            largest = 0.0
            for i in range(6):
                q[i] = start[i] + step[i]
                largest = max(largest, abs(step[i]))
                cosines[i], sines[i] = trial_cosines[i], trial_sines[i]
                error[i] = trial_error[i]
            drift += largest
            if trial > STALL_RATIO * squared:
                stalled += 1
                if chord:  # the old factors no longer contract (near a singularity): refactor
                    drift = math.inf
            else:
                stalled = 0
            squared = trial
        finite = math.isfinite(squared)
        for i in range(6):  # into [-pi, pi]
            values[m, i] = q[i] - TWO_PI * np.rint(q[i] / TWO_PI) if math.isfinite(q[i]) else q[i]
        values[m, POSITION] = position if finite else math.inf
        values[m, ROTATION] = rotation if finite else math.inf
        sigma = 0.0
        if finite:  # at the final point
            for i in range(3):
                point[i] = target[i, 3] - error[i]
            jacobian(axes, origins, point, matrix)
            sigma = smallest_singular_value(matrix, work, pivots)
        values[m, SIGMA] = sigma
        counts[m, ITERATIONS], counts[m, CONVERGED], counts[m, MERGED] = iteration, converged, -1
    if merge_tolerance > 0.0:
        merge(values, counts, group, merge_tolerance)


@kernel
def merge(values, counts, group, tolerance):
    """Mark each converged seed that agrees within ``tolerance`` (rad, every joint, modulo 2 pi)
    with an earlier unmerged converged seed of its group as merged into it (index in the group).

    Args:
        values: (M, 9) the refiner's values (q in columns 0-5).
        counts: (M, 3) its counts; the merged column is written.
        group: seeds per target.
        tolerance: rad.
    """
    for k in range(values.shape[0]):
        if not counts[k, CONVERGED]:
            continue
        first = k - k % group
        for j in range(first, k):
            if not counts[j, CONVERGED] or counts[j, MERGED] >= 0:
                continue
            same = True
            for i in range(6):
                difference = values[k, i] - values[j, i]
                difference -= TWO_PI * np.rint(difference / TWO_PI)
                if abs(difference) >= tolerance:
                    same = False
                    break
            if same:
                counts[k, MERGED] = j - first
                break


def run(
    frames: NDArray[np.float64],
    rows: NDArray[np.float64],
    offsets: NDArray[np.float64],
    targets: NDArray[np.float64],
    seeds: NDArray[np.float64],
    tolerances: tuple[float, float, float],
    limits: tuple[int, int],
) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
    """Call :func:`refine_seeds`; returns ``(values, counts)``.

    Args:
        frames: (2, 4, 4) ``(T_base, T_tool)`` (metres).
        rows: (6, 6) per joint ``(d, a, cos alpha, sin alpha, cos beta, sin beta)`` (metres).
        offsets: (6,) theta offsets (rad).
        targets: (T, 4, 4) target poses, C-contiguous; seed m aims at target ``m // (M / T)``.
        seeds: (M, 6) joint angles (rad), C-contiguous, M a multiple of T.
        tolerances: position (m), rotation (rad), merge (rad, 0: no merging).
        limits: max iterations, stall iterations.

    Returns:
        ``values`` (M, 9) float and ``counts`` (M, 3) integer (see the column constants).
    """
    m = seeds.shape[0]
    values = np.empty((m, 9))
    counts = np.empty((m, 3), dtype=np.intp)
    if m:
        refine_seeds(frames, rows, offsets, targets, seeds, m // targets.shape[0],
                     float(tolerances[0]), float(tolerances[1]), float(tolerances[2]),
                     int(limits[0]), int(limits[1]), values, counts)
    return values, counts
