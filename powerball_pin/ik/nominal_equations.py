"""The OPW closed form: thesis section 4.2 generalised to the OPW offsets, for one pose, as a kernel
on floats and arrays.

The equations are those of :mod:`powerball_pin.ik.analytic` (eq. 4.4-4.9, in DH angles
``t_i = q_i + o_i``): wrist centre ``w = p - d6 R e_z - d1 e_z``; elbow ``cos(beta) = (|w|^2 - a2^2
- d4^2) / (2 a2 d4)``; shoulder by subproblem 2, ``t1 = atan2(-w_y, -w_x)`` (right) or ``+ pi``
(left), ``t2 = atan2(Q, P) - atan2(w_z, u)``; wrist from ``4R6 = Ry(-(t2 - t3)) Rz(-t1) R =
Rz(t4) Ry(-t5) Rz(t6)``. Any OPW arm in the thesis's DH form with offsets
(:mod:`powerball_pin.ik.opw_geometry`) is solved by the same steps: a flange offset a6 moves the
wrist centre by ``-a6 R e_x``; a lateral offset b along axis 2 gives ``x1 . w = -+sqrt(|w_xy|^2 -
b^2)`` and a theta1 of its own to the left shoulder; a shoulder offset a1 gives each shoulder its
own elbow, ``|w|^2 -> (x1 . w - a1)^2 + w_z^2`` (a shoulder may be out of reach alone); the elbow
offset a3 is folded into d4 and o3 by the caller, and ``e^{i (o2 - t3)}`` of the wrist takes o2 less
its angle. Every offset term is guarded by its offset being non-zero, so the Powerball (all zero)
evaluates exactly the thesis form's operations (bitwise main's answers, tests/test_opw_kernel.py).
:func:`pose_branches` is written once, on floats and float arrays (no Python objects, no calls but
``math``), so that :mod:`powerball_pin.ik.nominal_kernel` can compile it with Numba; interpreted
(this module, no Numba import) it gives bitwise the same results (tested on 10,000 random poses).

:func:`pose_branches` also validates the pose (finite, last row ``[0, 0, 0, 1]``, ``|R^T R - I|
<= 1e-6``, det > 0) and checks the joint limits, so one call gives all eight branches with their
topology (branch index, Table 4.3 order), singularity bits and limit flags (bits of one int64 per
branch, :mod:`powerball_pin.ik.analytic`; UNREACHABLE on the four branches of a shoulder that cannot
reach).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .analytic import (
    BAD_POSE,
    BAD_PREVIOUS,
    DUPLICATE_MASK,
    ELBOW_FOLDED,
    ELBOW_STRETCHED,
    NEAR,
    REACH_TOLERANCE,
    REACHABLE,
    SEED_ELBOW_MARGIN,
    SHOULDER,
    SHOULDER_TOLERANCE,
    SINGULAR_TOLERANCE,
    UNREACHABLE,
    UNREACHABLE_POSE,
    WITHIN,
    WRIST,
    WRIST_TOLERANCE,
    KernelConstants,
)
from .limits import LIMIT_TOLERANCE, MAX_ROUNDOFF_TOLERANCE
from .poses import ROTATION_TOLERANCE_INPUT

# layout of the constants array
D1, D6, A2, D4, LENGTHS_SQUARED, HALF_INVERSE, O1, C1O, S1O, C2O, S2O, C3O, S3O, O4, O5, O6 = range(
    16
)
LOW, HIGH, NEAR_LOW, NEAR_HIGH = 16, 22, 28, 34
A1, B, A6, C2W, S2W = 40, 41, 42, 43, 44  # the OPW offsets (m), e^{i (o2 - elbow offset angle)}
CONSTANTS_SIZE = 45

# the state between the passes (flags[8 i]) beyond the branch bits
ELBOW_BITS = ELBOW_STRETCHED | ELBOW_FOLDED
SHOULDER1_SHIFT = 12
"""The left shoulder's elbow bits are ELBOW_BITS << 12 (bits 16, 17; wrist bits 12-15)."""
OUT_SHIFT = 18
"""Bit 18 + s: shoulder s cannot reach with its elbow (a shoulder offset only)."""

_SEED_LIMIT = math.cos(SEED_ELBOW_MARGIN)
_SHOULDER_SQUARED = SHOULDER_TOLERANCE * SHOULDER_TOLERANCE
_PI = math.pi

Floats = NDArray[np.float64] | list[float] | tuple[float, ...]
Buffer = NDArray[np.float64] | list[float]
Integers = NDArray[np.int64] | list[int]
_TWO_PI = 2.0 * math.pi
NO_PREVIOUS = np.zeros(6)
"""The ``previous`` argument when there is none (compiled kernel)."""
NO_PREVIOUS_LIST = [0.0] * 6
"""The ``previous`` argument when there is none (interpreted kernel)."""


def constants_array(constants: KernelConstants, lower: NDArray[np.float64] | None = None,
                    upper: NDArray[np.float64] | None = None,
                    offsets: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
                    ) -> NDArray[np.float64]:
    """The (CONSTANTS_SIZE,) float array :func:`pose_branches` reads: the geometry of
    ``constants`` (m, rad) and the joint limits (rad; none: every joint free).

    Args:
        constants: the per-geometry constants of :func:`powerball_pin.ik.analytic.kernel_constants`
            (an OPW arm's with the elbow offset folded: ``d4 = hypot(a3, d4)``, ``o3`` less
            ``atan2(a3, d4)``, :mod:`powerball_pin.ik.opw_geometry`).
        lower: (6,) lower joint limits, rad, or None.
        upper: (6,) upper joint limits, rad, or None.
        offsets: the OPW offsets ``(a1, b, a6, elbow angle)``: shoulder offset a1 along x1 (m),
            lateral offset b along axis 2 (m), flange offset a6 along x6 (m) and the elbow
            offset's angle ``atan2(a3, d4)`` (rad); all 0 on the Powerball (the thesis form).

    Returns:
        The constants array (limits widened by LIMIT_TOLERANCE and MAX_ROUNDOFF_TOLERANCE).
    """
    c = constants
    values = np.empty(CONSTANTS_SIZE)
    values[:LOW] = (c.d1, c.d6, c.a2, c.d4, c.lengths_squared, c.half_inverse, c.o1, *c.unit1,
                    *c.unit2, *c.unit3, c.o4, c.o5, c.o6)
    low = np.full(6, -np.inf) if lower is None else np.asarray(lower, dtype=float)
    high = np.full(6, np.inf) if upper is None else np.asarray(upper, dtype=float)
    values[LOW:HIGH] = low - LIMIT_TOLERANCE
    values[HIGH:NEAR_LOW] = high + LIMIT_TOLERANCE
    values[NEAR_LOW:NEAR_HIGH] = low - MAX_ROUNDOFF_TOLERANCE
    values[NEAR_HIGH:A1] = high + MAX_ROUNDOFF_TOLERANCE
    a1, b, a6, elbow_angle = (float(x) for x in offsets)
    values[A1], values[B], values[A6] = a1, b, a6
    cos2, sin2 = c.unit2
    cos_e, sin_e = math.cos(elbow_angle), math.sin(elbow_angle)  # e^{i o2} e^{-i elbow angle}
    values[C2W:] = (cos2 * cos_e + sin2 * sin_e, sin2 * cos_e - cos2 * sin_e) if elbow_angle else (
        cos2, sin2)
    return values


def pose_branches(c: Floats, poses: Floats, i: int, previous: Floats, has_previous: bool,
                  seeding: bool, keep_twins: bool, q: Buffer, flags: Integers, scratch: Buffer,
                  n: int, phase: int) -> int:
    """All eight branches of one flange pose (or of poses ``i`` .. N - 1) in the base frame,
    written into ``q`` and ``flags``.

    The work is two passes around the 19 ``atan2`` of the branches: pass 1 computes their
    arguments (into ``scratch``), pass 2 assembles the angles from their values (``phase`` 0: both
    passes with ``math.atan2`` between, one pose; 1 or 2: one pass of one pose; 3 or 4: pass 1 or
    2 of every pose from ``i`` on, so that a batch evaluates the ``atan2`` of a block of poses in
    one vectorised call between them, with one kernel call per pass and block: a call per pose
    cost about as much as the pass itself).

    Args:
        c: constants (:func:`constants_array`).
        poses: (16 N,) the entries of N 4 x 4 poses ``[R | p; 0 0 0 1]`` (row-major, metres).
            Every argument is a flat float64 (int64) array for the compiled kernel (flat: no array
            views inside the kernel), or a list of Python floats (ints) interpreted (there Python
            floats are several times faster than NumPy scalars).
        i: the pose to solve (entries ``16 i`` to ``16 i + 15``; its output at ``48 i`` in ``q``
            and ``8 i`` in ``flags``).
        previous: (6,) or (6 N,) joint angles (rad) that fix theta1 and theta4 at the shoulder
            and wrist singularities when ``has_previous`` (else 0).
        has_previous: whether ``previous`` is given.
        seeding: eight distinct seeds (elbow kept SEED_ELBOW_MARGIN off stretched/folded, no
            duplicates) for the refinement of a non-nominal model.
        keep_twins: keep coinciding branches at singularities (the batch); else each one is a copy
            of the branch it coincides with and names it in ``flags`` (the single pose).
        q: (48 N,) output joint angles (rad, in [-pi, pi]): branch k of pose i at 48 i + 6 k ..
            48 i + 6 k + 5, Table 4.3 branch order.
        flags: (8 N,) output branch flags (bits, see the module); after pass 1 ``flags[8 i]``
            holds the pose's state for pass 2.
        scratch: (2 S n,) (or longer; S = :func:`atan2_slots`, 19 without a shoulder or lateral
            offset, else 22) the atan2 arguments and values: ``y_m`` at ``m n + i``, ``x_m`` at
            ``(S + m) n + i`` (m < S; 19 the left theta1 with a lateral offset, 20-21 the left
            shoulder's theta3 with a shoulder offset); ``atan2(y_m, x_m)`` replaces ``y_m``.
        n: the number of poses ``scratch`` holds (1 for one pose).
        phase: 0 (both passes), 1 (arguments) or 2 (assembly) of pose ``i``; 3 (arguments) or 4
            (assembly) of poses ``i`` .. N - 1: pass 3 marks an unreachable pose with
            ``flags[8 i] = -1``, pass 4 gives it zero angles and UNREACHABLE flags.

    Returns:
        REACHABLE, UNREACHABLE_POSE (one pose; q and flags untouched), or, for the first pose
        ``j`` refused, ``BAD_POSE + 4 j`` (not a finite rigid transform) or ``BAD_PREVIOUS + 4 j``
        (not finite); ``j = i`` for one pose (phase 0-2: ``i = 0`` gives the bare status).
    """
    low1, low2, low3, low4, low5, low6 = c[LOW:LOW + 6]  # joint limits, widened (rad)
    high1, high2, high3, high4, high5, high6 = c[HIGH:HIGH + 6]
    loose_low1, loose_low2, loose_low3, loose_low4, loose_low5, loose_low6 = c[NEAR_LOW:NEAR_HIGH]
    loose_high1, loose_high2, loose_high3, loose_high4, loose_high5, loose_high6 = c[NEAR_HIGH:A1]
    a1, b_offset, a6 = c[A1], c[B], c[A6]  # OPW offsets (m): 0 on the Powerball
    split = a1 != 0.0  # a shoulder offset: each shoulder has its own elbow
    lateral = b_offset != 0.0  # a lateral offset: the left shoulder has its own theta1
    offset_reach = split or lateral  # the elbow's reach is not |w|^2
    slots = 22 if offset_reach else 19
    shoulder_passes = 2 if split else 1
    batch = phase >= 3  # a block: poses i .. N - 1
    step = phase - 2 if batch else phase
    first = i
    for i in range(first, len(poses) // 16 if batch else first + 1):
        p, b, f = 16 * i, 48 * i, 8 * i  # pose i's entries, angles, flags
        v = 6 * i if len(previous) > 6 else 0  # its previous configuration (one row: shared)
        y0, x0 = i, slots * n + i  # scratch: y_m at y0 + m n, x_m at x0 + m n
        a0 = y0  # atan2(y_m, x_m) replaces y_m
        twins = keep_twins or seeding
        o4, o5, o6 = c[O4], c[O5], c[O6]
        if step == 2:
            state = flags[f]
            if state == -1:  # unreachable (batch): zeros, no branch
                for k in range(8):
                    flags[f + k] = UNREACHABLE
                for j in range(48):
                    q[b + j] = 0.0
                continue
        else:
            r00, r01, r02, px = poses[p], poses[p + 1], poses[p + 2], poses[p + 3]
            r10, r11, r12, py = poses[p + 4], poses[p + 5], poses[p + 6], poses[p + 7]
            r20, r21, r22, pz = poses[p + 8], poses[p + 9], poses[p + 10], poses[p + 11]
            t = ROTATION_TOLERANCE_INPUT  # |R^T R - I| entries (NaN fails every comparison)
            norm0 = r00 * r00 + r10 * r10 + r20 * r20
            norm1 = r01 * r01 + r11 * r11 + r21 * r21
            norm2 = r02 * r02 + r12 * r12 + r22 * r22
            dot01 = r00 * r01 + r10 * r11 + r20 * r21
            dot02 = r00 * r02 + r10 * r12 + r20 * r22
            dot12 = r01 * r02 + r11 * r12 + r21 * r22
            determinant = (r10 * r21 - r20 * r11) * r02 + (r20 * r01 - r00 * r21) * r12 + (
                r00 * r11 - r10 * r01) * r22
            if not (abs(norm0 - 1.0) <= t and abs(norm1 - 1.0) <= t and abs(norm2 - 1.0) <= t
                    and abs(dot01) <= t and abs(dot02) <= t and abs(dot12) <= t
                    and determinant > 0.0 and abs(px) < 1e300 and abs(py) < 1e300
                    and abs(pz) < 1e300):
                return BAD_POSE + 4 * i
            if not (poses[p + 12] == 0.0 and poses[p + 13] == 0.0 and poses[p + 14] == 0.0
                    and poses[p + 15] == 1.0):
                return BAD_POSE + 4 * i
            if has_previous:
                for j in range(6):
                    if not -1e300 < previous[v + j] < 1e300:
                        return BAD_PREVIOUS + 4 * i
            d1, d6, a2, d4 = c[D1], c[D6], c[A2], c[D4]
            c1o, s1o, c2o, s2o, c3o, s3o = c[C1O], c[S1O], c[C2O], c[S2O], c[C3O], c[S3O]
            c2w, s2w = c[C2W], c[S2W]
            o4, o5, o6 = c[O4], c[O5], c[O6]

            # 1. wrist centre from the shoulder (eq. 4.4-4.5; OPW: less a flange offset a6 x6)
            wx = px - d6 * r02
            wy = py - d6 * r12
            wz = pz - d6 * r22 - d1
            if a6 != 0.0:
                wx, wy, wz = wx - a6 * r00, wy - a6 * r10, wz - a6 * r20
            horizontal_squared = wx * wx + wy * wy
            distance_squared = horizontal_squared + wz * wz

            # 2. shoulder, subproblem 2 (eq. 4.7): right puts the wrist centre on -x1 (x1 . w =
            # u < 0). OPW lateral offset b: z1 . w = -s1 wx + c1 wy = b, so x1 . w = -+rho,
            # rho = sqrt(|w_xy|^2 - b^2), (c1, s1) = (u wx + b wy, u wy - b wx) / |w_xy|^2
            on_axis = horizontal_squared < _SHOULDER_SQUARED
            shoulder_bits = 0
            if lateral:
                horizontal = math.sqrt(horizontal_squared)
                if horizontal < abs(b_offset) - SHOULDER_TOLERANCE:  # no q1 has z1 . w = b
                    if not batch:
                        return UNREACHABLE_POSE
                    flags[f] = -1
                    continue
                rho_squared = horizontal_squared - b_offset * b_offset
                rho = 0.0 if rho_squared < _SHOULDER_SQUARED else math.sqrt(rho_squared)
                shoulder_bits = SHOULDER if rho == 0.0 else 0
                scale = 1.0 / horizontal_squared
                u = -rho
                c1, s1 = (u * wx + b_offset * wy) * scale, (u * wy - b_offset * wx) * scale
                left_c1 = (rho * wx + b_offset * wy) * scale
                left_s1 = (rho * wy - b_offset * wx) * scale
                scratch[y0 + 19 * n] = left_s1 * c1o - left_c1 * s1o  # m = 19: left theta1
                scratch[x0 + 19 * n] = left_c1 * c1o + left_s1 * s1o
                left_u = rho  # x1 . w of the left shoulder
            elif on_axis:
                t1 = (previous[v] if has_previous else 0.0) + c[O1]
                c1, s1 = math.cos(t1), math.sin(t1)
                u = c1 * wx + s1 * wy
                left_c1, left_s1, left_u = -c1, -s1, -u
                shoulder_bits = SHOULDER
            else:
                horizontal = math.sqrt(horizontal_squared)
                scale = -1.0 / horizontal
                c1, s1, u = wx * scale, wy * scale, -horizontal
                left_c1, left_s1, left_u = -c1, -s1, horizontal
            scratch[y0], scratch[x0] = s1 * c1o - c1 * s1o, c1 * c1o + s1 * s1o  # m = 0: theta1

            # 3. elbow, law of cosines (eq. 4.6) in each shoulder's arm plane: beta = t3 + pi/2,
            # elbow up beta >= 0 (OPW: t3 folded by the elbow offset, d4 -> hypot(a3, d4); with a
            # shoulder offset a1 each shoulder has its own reach (u - a1)^2 + wz^2). At a
            # stretched or folded elbow (1 - |cos(beta)| < 1e-12, beta < 1.5e-6 rad) beta is
            # snapped to 0 or pi: q2, q3 are then the mid-point of the two coinciding elbow
            # branches (within 1.5e-6 rad of either, the pose error of the snap below 1e-13 m),
            # and the wrist angles follow from an exact R03 (unsnapped, q2 and q3 carry the square
            # root of round-off, ~1e-8 rad, and at the triple singularity theta4 took the
            # direction of that noise).
            state = shoulder_bits if not seeding else 0
            reach = 0  # bit s: shoulder s reaches
            cos_beta0 = sin_beta0 = cos_beta1 = sin_beta1 = 0.0
            square0 = square1 = 0.0
            for shoulder in range(shoulder_passes):
                if offset_reach:
                    planar = (u if shoulder == 0 else left_u) - a1
                    reach_squared = planar * planar + wz * wz
                else:
                    reach_squared = distance_squared
                cos_beta = (reach_squared - c[LENGTHS_SQUARED]) * c[HALF_INVERSE]
                elbow_bits = 0
                if seeding:
                    cos_beta = max(-_SEED_LIMIT, min(_SEED_LIMIT, cos_beta))
                elif cos_beta >= 1.0 - SINGULAR_TOLERANCE:
                    if cos_beta > 1.0 + REACH_TOLERANCE:
                        continue
                    cos_beta, elbow_bits = 1.0, ELBOW_STRETCHED
                elif cos_beta <= -1.0 + SINGULAR_TOLERANCE:
                    if cos_beta < -1.0 - REACH_TOLERANCE:
                        continue
                    cos_beta, elbow_bits = -1.0, ELBOW_FOLDED
                reach |= 1 << shoulder
                sin_beta = math.sqrt(1.0 - cos_beta * cos_beta)
                inverse_square = 1.0 / reach_squared if reach_squared > 0.0 else 0.0
                if shoulder == 0:
                    cos_beta0, sin_beta0, square0 = cos_beta, sin_beta, inverse_square
                    state |= elbow_bits
                else:
                    cos_beta1, sin_beta1, square1 = cos_beta, sin_beta, inverse_square
                    state |= elbow_bits << SHOULDER1_SHIFT
            if reach == 0:
                if not batch:
                    return UNREACHABLE_POSE
                flags[f] = -1
                continue
            if split:
                state |= (3 - reach) << OUT_SHIFT  # bit OUT_SHIFT + s: shoulder s out of reach
            else:
                cos_beta1, sin_beta1, square1 = cos_beta0, sin_beta0, square0
                state |= (state & ELBOW_BITS) << SHOULDER1_SHIFT
            # rows 0, 1 of Rz(-t1) R (columns 0 and 2) of each shoulder
            n00, n02 = c1 * r00 + s1 * r10, c1 * r02 + s1 * r12
            m10, m12 = c1 * r10 - s1 * r00, c1 * r12 - s1 * r02
            if lateral:
                left_n00, left_n02 = left_c1 * r00 + left_s1 * r10, left_c1 * r02 + left_s1 * r12
                left_m10, left_m12 = left_c1 * r10 - left_s1 * r00, left_c1 * r12 - left_s1 * r02
            else:  # the left shoulder (t1 + pi) negates them
                left_n00, left_n02, left_m10, left_m12 = -n00, -n02, -m10, -m12
            p2 = q2_along = ec = es = cos3 = 0.0
            # the second root of a double root is not computed but copied (unless twins); with a
            # shoulder offset per shoulder (its own elbow), below
            elbows = 1 if state & ELBOW_BITS and not twins and not split else 2
            shoulders = 1 if state & SHOULDER and not twins and not split else 2
            for elbow in range(elbows):
                sign = 1.0 - 2.0 * elbow
                for shoulder in range(shoulders):
                    if split and (state >> (OUT_SHIFT + shoulder) & 1 or (
                            elbow == 1 and not twins
                            and state >> (SHOULDER1_SHIFT * shoulder) & ELBOW_BITS)):
                        continue
                    if shoulder == 0 or split:
                        if shoulder == 0:
                            cos_beta, sin_beta, inverse_square = cos_beta0, sin_beta0, square0
                        else:
                            cos_beta, sin_beta, inverse_square = cos_beta1, sin_beta1, square1
                        lateral_p = a2 + d4 * cos_beta  # P of subproblem 2; Q = d4 sin(beta)
                        along = d4 * sin_beta
                        sin3 = -cos_beta  # t3 = beta - pi/2: sin t3 = -cos(beta), cos t3 = +-sin
                        cos3 = sign * sin_beta
                        q_along = sign * along
                        # (P + iQ) e^{-i o2}: theta2 - o2 from atan2; e^{i (o2 - t3)} / |w|^2
                        # turns it into phi = t2 - t3 (OPW: o2 less the elbow offset's angle)
                        p2 = lateral_p * c2o + q_along * s2o
                        q2_along = q_along * c2o - lateral_p * s2o
                        ec = (c2w * cos3 + s2w * sin3) * inverse_square
                        es = (s2w * cos3 - c2w * sin3) * inverse_square
                        m = (1 + elbow if shoulder == 0 else 20 + elbow) * n  # theta3
                        scratch[y0 + m], scratch[x0 + m] = (sin3 * c3o - cos3 * s3o,
                                                            cos3 * c3o + sin3 * s3o)
                    if shoulder == 0:
                        uk, n00k, n02k, m10k, m12k = u, n00, n02, m10, m12
                    else:
                        uk, n00k, n02k, m10k, m12k = left_u, left_n00, left_n02, left_m10, left_m12
                    if split:
                        uk = uk - a1
                    # e^{i (t2 - o2)} ~ (P' + i Q')(u - i wz)
                    x2 = p2 * uk + q2_along * wz
                    y2 = q2_along * uk - p2 * wz
                    cp = x2 * ec - y2 * es  # phi = t2 - t3
                    sp = x2 * es + y2 * ec
                    # 4. wrist: M = 4R6 = Ry(-phi) Rz(-t1) R  (eq. 4.8)
                    m00, m02 = cp * n00k - sp * r20, cp * n02k - sp * r22
                    m20, m22 = sp * n00k + cp * r20, sp * n02k + cp * r22
                    s5_squared = m02 * m02 + m12k * m12k
                    s5 = math.sqrt(s5_squared)
                    combination = 2 * elbow + shoulder
                    m = (3 + 4 * combination) * n  # m = 3 + 4 combination + (theta2, t4, t5, t6)
                    scratch[y0 + m], scratch[x0 + m] = y2, x2
                    if s5 < WRIST_TOLERANCE:  # theta4 = previous (or 0), theta6 solved
                        t4 = (previous[v + 3] if has_previous else 0.0) + o4
                        c4, s4 = math.cos(t4), math.sin(t4)
                        scratch[y0 + m + n], scratch[x0 + m + n] = s4, c4
                        scratch[y0 + m + 3 * n] = c4 * m10k - s4 * m00
                        scratch[x0 + m + 3 * n] = m22 * (c4 * m00 + s4 * m10k) + s5 * m20
                        state |= 1 << (12 + combination)
                    else:  # cos t4 = -m02 / s5, sin t4 = -m12 / s5; t6 arguments scaled by s5
                        scratch[y0 + m + n], scratch[x0 + m + n] = -m12k, -m02
                        scratch[y0 + m + 3 * n] = m12k * m00 - m02 * m10k
                        scratch[x0 + m + 3 * n] = s5_squared * m20 - m22 * (m02 * m00 + m12k * m10k)
                    scratch[y0 + m + 2 * n], scratch[x0 + m + 2 * n] = s5, m22
            if step == 1:
                flags[f] = state
                continue
            for m in range(slots):
                scratch[a0 + m] = math.atan2(scratch[y0 + m], scratch[x0 + m])

        # pass 2: the angles (in [-pi, pi]) and flags of the eight branches
        shoulder_bits = state & SHOULDER
        wrist_offsets = o4 != 0.0 or o5 != 0.0 or o6 != 0.0
        q1 = scratch[a0]
        computed = 0  # bit k: branch k computed
        elbow_bits = state & ELBOW_BITS
        elbows = 1 if elbow_bits != 0 and not twins and not split else 2
        shoulders = 1 if shoulder_bits != 0 and not twins and not split else 2
        own_elbow = elbow_bits
        for elbow in range(elbows):
            q3 = scratch[a0 + (1 + elbow) * n]
            for shoulder in range(shoulders):
                k = 4 * elbow + shoulder  # Table 4.3 order: k = 4 elbow + 2 wrist + shoulder
                down = k + 2  # wrist down: (t4 + pi, -t5, t6 + pi), still in [-pi, pi]
                r, d = b + 6 * k, b + 6 * down
                if split:  # this shoulder's elbow: q3 (slots 20, 21), reach, double root
                    own_elbow = state >> (SHOULDER1_SHIFT * shoulder) & ELBOW_BITS
                    if elbow == 1 and own_elbow and not twins:
                        continue
                    q3 = scratch[a0 + (1 + elbow if shoulder == 0 else 20 + elbow) * n]
                    if state >> (OUT_SHIFT + shoulder) & 1:  # it cannot reach: no branch
                        for j in range(6):
                            q[r + j] = 0.0
                            q[d + j] = 0.0
                        flags[f + k] = UNREACHABLE
                        flags[f + down] = UNREACHABLE
                        computed |= (1 << k) | (1 << down)
                        continue
                if shoulder == 0:
                    q1k = q1
                elif lateral:
                    q1k = scratch[a0 + 19 * n]
                else:
                    q1k = q1 - _PI if q1 > 0.0 else q1 + _PI  # + pi
                combination = 2 * elbow + shoulder
                m = a0 + (3 + 4 * combination) * n
                q2, t4, t5, t6 = scratch[m], scratch[m + n], scratch[m + 2 * n], scratch[m + 3 * n]
                wrist = WRIST if state >> (12 + combination) & 1 else 0
                bits = own_elbow | shoulder_bits | wrist
                if wrist_offsets:
                    q4, q5, q6, q5_down = t4 - o4, t5 - o5, t6 - o6, -t5 - o5
                    # to [-pi, pi] (each is in [-3 pi, 3 pi])
                    q4 = q4 - _TWO_PI if q4 > _PI else (q4 + _TWO_PI if q4 < -_PI else q4)
                    q5 = q5 - _TWO_PI if q5 > _PI else (q5 + _TWO_PI if q5 < -_PI else q5)
                    q6 = q6 - _TWO_PI if q6 > _PI else (q6 + _TWO_PI if q6 < -_PI else q6)
                    q5_down = q5_down - _TWO_PI if q5_down > _PI else (
                        q5_down + _TWO_PI if q5_down < -_PI else q5_down)
                else:
                    q4, q5, q6, q5_down = t4, t5, t6, -t5
                q[r], q[r + 1], q[r + 2], q[r + 3], q[r + 4], q[r + 5] = q1k, q2, q3, q4, q5, q6
                q[d], q[d + 1], q[d + 2] = q1k, q2, q3
                q[d + 3] = q4 - _PI if q4 > 0.0 else q4 + _PI  # t4 + pi, t6 + pi in [-pi, pi]
                q[d + 4] = q5_down
                q[d + 5] = q6 - _PI if q6 > 0.0 else q6 + _PI
                flags[f + k] = bits
                flags[f + down] = bits
                computed |= (1 << k) | (1 << down)
                if bits & WRIST and not twins:  # the wrist-down twin of a wrist singularity
                    for j in range(6):
                        q[b + 6 * down + j] = q[b + 6 * k + j]
                    flags[f + down] = bits | (k + 1)
        if computed != 255:  # a branch coincides with one on the canonical side (same wrist bit)
            for k in range(8):
                if not computed >> k & 1:
                    source = k - 4 if k >= 4 and (state >> (SHOULDER1_SHIFT * (k & 1))
                                                  ) & ELBOW_BITS else k
                    source = source - 1 if shoulder_bits != 0 and source % 2 == 1 else source
                    for j in range(6):
                        q[b + 6 * k + j] = q[b + 6 * source + j]
                    duplicate = flags[f + source] & DUPLICATE_MASK
                    flags[f + k] = (flags[f + source] & ~DUPLICATE_MASK) | (
                        duplicate if duplicate else source + 1
                    )
        for k in range(8):  # joint limits (the constants in locals: no reload per branch)
            r = b + 6 * k
            j1, j2, j3, j4, j5, j6 = q[r], q[r + 1], q[r + 2], q[r + 3], q[r + 4], q[r + 5]
            if (low1 <= j1 <= high1 and low2 <= j2 <= high2 and low3 <= j3 <= high3
                    and low4 <= j4 <= high4 and low5 <= j5 <= high5 and low6 <= j6 <= high6):
                flags[f + k] |= WITHIN
            elif (loose_low1 <= j1 <= loose_high1 and loose_low2 <= j2 <= loose_high2
                  and loose_low3 <= j3 <= loose_high3 and loose_low4 <= j4 <= loose_high4
                  and loose_low5 <= j5 <= loose_high5 and loose_low6 <= j6 <= loose_high6):
                flags[f + k] |= NEAR
        if split:  # a shoulder out of reach: its zeros are no branch within the limits
            for k in range(8):
                if flags[f + k] & UNREACHABLE:
                    flags[f + k] = UNREACHABLE
    return REACHABLE


def atan2_slots(c: Floats) -> int:
    """The number of ``atan2`` per pose of :func:`pose_branches` with constants ``c``.

    Args:
        c: constants (:func:`constants_array`).

    Returns:
        19 (the thesis form), or 22 with a shoulder offset a1 or a lateral offset b.
    """
    return 22 if c[A1] != 0.0 or c[B] != 0.0 else 19
