"""Compiled helpers of the refined path around the refiner (a calibrated Powerball's IK).

Imported on first use of the refined path (it imports Numba, as
:mod:`powerball_pin.ik.refine_kernel` does): the seeds of N poses (:func:`kernel_seeds`), the wrist
margin of the Powerball kernel's seeds (:func:`wrist_margin`) and the masks of a refined batch
(:func:`batch_masks`), compiled by :func:`powerball_pin.compiled.kernel` (interpreted without
Numba, same results).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..compiled import kernel
from .analytic import KernelConstants
from .batch import analytic_poses
from .kernel_choice import seed_kernel

TWO_PI = 2.0 * math.pi
CONVERGED, MERGED, SIGMA = 1, 2, 8
"""Columns of the refiner's counts and values (:mod:`powerball_pin.ik.refine_kernel`)."""


@kernel
def wrist_margin(seeds, offset, margin):
    """Keep the wrist angle ``t5 = q5 + o5`` of Powerball-kernel seeds (M, 6), in place, at least
    ``margin`` (rad) from 0 on its branch's side: wrist up (branches k = m % 8 in 0, 1, 4, 5)
    ``t5 >= margin``, wrist down ``t5 <= -margin``, with ``t5`` taken in [-pi, pi) as
    ``(t5 + pi) mod 2 pi - pi``. Near the aligned wrist a seed on the wrong side leaves the damped
    Newton in the valley between the two wrist branches.

    Args:
        seeds: (M, 6) joint angles (rad), M a multiple of 8 (Table 4.3 branch order), changed in
            place.
        offset: the theta offset o5 of joint 5 (rad).
        margin: the smallest ``|t5|`` kept (rad).
    """
    for m in range(seeds.shape[0]):
        t5 = (seeds[m, 4] + offset + math.pi) % TWO_PI - math.pi
        if m & 2 == 0:  # k in (0, 1, 4, 5)
            t5 = max(t5, margin)
        else:
            t5 = min(t5, -margin)
        seeds[m, 4] = t5 - offset


@kernel
def batch_masks(values, counts, limits, roundoff, sigma_tolerance, q, valid, within, singular,
                near, width=8):
    """The masks of a refined batch in one pass, for joint ranges inside [-pi, pi] (the refiner's
    angles are then the only candidates): ``valid`` = converged and not merged; ``q`` the angles
    (0 where not valid); ``within`` = valid and ``lower - tol <= q <= upper + tol`` on every joint;
    ``near`` = valid, not within, and ``max_i max(lower_i - q_i, q_i - upper_i) <= roundoff`` (the
    branches the caller rechecks with the conditioning-aware round-off tolerance); ``singular`` =
    valid and ``sigma_min < sigma_tolerance``. With ``width`` > 8 the eight rows of pose p go to
    output rows ``p width .. p width + 7`` and the rest of the pose's rows are cleared (not valid,
    q 0): the extra slots of the refined result.

    Args:
        values: (M, 9) the refiner's values (q, errors, sigma_min).
        counts: (M, 3) its counts (iterations, converged, merged into).
        limits: (4, 6) rows ``lower - tol``, ``upper + tol``, ``lower``, ``upper`` (rad).
        roundoff: the largest excess (rad) rechecked.
        sigma_tolerance: the singular flag's threshold.
        q: (M, 6) out: joint angles (rad).
        valid: (M,) bool out.
        within: (M,) bool out.
        singular: (M,) bool out.
        near: (M,) bool out.
        width: output rows per pose (8, or 16 with the extra slots; outputs M / 8 * width rows).
    """
    for m in range(values.shape[0]):
        out = (m // 8) * width + m % 8
        ok = counts[m, CONVERGED] != 0 and counts[m, MERGED] < 0
        valid[out] = ok
        inside = ok
        excess = -math.inf
        for i in range(6):
            angle = values[m, i] if ok else 0.0
            q[out, i] = angle
            if not limits[0, i] <= angle <= limits[1, i]:
                inside = False
            excess = max(excess, max(limits[2, i] - angle, angle - limits[3, i]))
        within[out] = inside
        near[out] = ok and not inside and excess <= roundoff
        singular[out] = ok and values[m, SIGMA] < sigma_tolerance
        if m % 8 == 7:
            for extra in range(out + 1, out + width - 7):
                valid[extra] = within[extra] = near[extra] = singular[extra] = False
                for i in range(6):
                    q[extra, i] = 0.0


def kernel_seeds(kernel_constants: NDArray[np.float64], constants: KernelConstants,
                 flange: NDArray[np.float64], previous: NDArray[np.float64] | None,
                 wrist_offset: float, margin: float) -> NDArray[np.float64]:
    """The refined path's seeds of N poses from the Powerball kernel of the nearest nominal-type
    geometry, in seeding mode (eight distinct branches), with the wrist margin.

    Args:
        kernel_constants: the kernel's constants array
            (:func:`powerball_pin.ik.nominal_equations.constants_array`).
        constants: the same geometry's :class:`~powerball_pin.ik.analytic.KernelConstants`.
        flange: (N, 4, 4) flange poses in the base frame (metres).
        previous: (N, 6) or (6,) joint angles (rad) fixing the free angles at singularities, or
            None.
        wrist_offset: the theta offset o5 (rad).
        margin: the wrist margin (rad).

    Returns:
        (N, 8, 6) seeds (rad): the compiled kernel's batch when Numba is loaded, else (or for a
        pose whose last row is only within 1e-9 of ``[0, 0, 0, 1]``) the NumPy batch.
    """
    seeds = None
    if seed_kernel()[1]:
        from .nominal_kernel import batch_branches

        bad, seeds = batch_branches(kernel_constants, np.ascontiguousarray(flange), previous,
                                    True)[:2]
        if bad >= 0:
            seeds = None
    if seeds is None:
        seeds = np.ascontiguousarray(analytic_poses(constants, flange, previous, True, None)[0])
    wrist_margin(seeds.reshape(-1, 6), wrist_offset, margin)
    return seeds
