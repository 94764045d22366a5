"""The refined path's search along the wrist family: the solutions of a calibrated arm beyond 8.

At the wrist singularity of the ideal arm (axes 4 and 6 aligned) its solutions form circles: with
the axes parallel, turning joint 4 by ``d`` and joint 6 by ``-d`` (antiparallel: ``+d``) keeps the
pose. A calibrated arm near that singularity keeps only finitely many points of each circle, and
there may be four on one circle where the ideal arm's branches give two (the wrist pair ``k``,
``k ^ 2``): the pose has ten or twelve solutions, and Newton from the eight ideal branches finds
only eight of them (measured: every producing configuration the refined path missed on 100,000
random configurations of the demo's calibrated Powerball and IRB 120-, KR 6-, UR5-type models had
the wrist within 0.13 rad of aligned, and ten solutions).

:func:`family_seeds` puts seeds on those circles: for every found branch whose wrist is within
:data:`WRIST_ALIGNMENT` of aligned, the branch with joints 4 and 6 turned by each of
:data:`FAMILY_TURNS`. Newton on the calibrated model converges each to a point of the circle
(often one already found); the new ones are the extra solutions. On the UR family axes 4 and 6
are parallel but offset (by d5): the seeds keep the orientation and are near the circle, where
joints 2-4 move too (tests/test_ik_fallback.py checks both).

The angle between axes 4 and 6 depends only on ``q5``: with the unit axes ``h_4, h_5, h_6`` of the
ideal chain at ``q = 0`` (:class:`powerball_pin.ik.chain.Chain`),
``cos(angle) = h_4 . rot(h_5, q5) h_6 = A cos q5 + B sin q5 + C`` with
``A = h_4 . h_6 - (h_4 . h_5)(h_5 . h_6)``, ``B = h_4 . (h_5 x h_6)``,
``C = (h_4 . h_5)(h_5 . h_6)`` (Rodrigues' formula).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

WRIST_ALIGNMENT = 0.18
"""A found branch is searched along its wrist family when axes 4 and 6 are within this angle (rad)
of parallel or antiparallel (the missed solutions were within 0.13 rad; docs/ik.md)."""

FAMILY_ITERATIONS, FAMILY_STALL = 15, 5
"""Newton steps at most, and stalling steps in a row, of a family seed (a seed that has not
converged by then is far from every solution of the circle; the branch refinement: 30 and 8)."""

FAMILY_TURNS = tuple(np.pi / 4 * np.array([1, 2, 3, 5, 6, 7]))
"""The turns ``d`` (rad) of joint 4 (and ``-d`` or ``+d`` of joint 6) seeded on each circle; the
branch itself (0) and its wrist partner (about pi) are on it already. (Turns of pi/3 missed 3
solutions in 100,000 poses where pi/4 missed none: Newton's reach along a circle is short.)"""

SHOULDER_RADIUS = 0.01
"""The shoulder circles are searched when the wrist centre is within this distance (m) of axis 1
(an arm without a lateral shoulder offset: the ideal arm's solutions there turn about axis 1)."""

SHOULDER_OFFSET_TOLERANCE = 1e-9
"""An ideal arm with a lateral offset (along axis 2) below this (m) has the shoulder circles."""


def wrist_coefficients(h: NDArray[np.float64]) -> tuple[float, float, float]:
    """``(A, B, C)`` of ``cos(angle between axes 4 and 6) = A cos q5 + B sin q5 + C``.

    Args:
        h: (6, 3) unit joint axes at ``q = 0`` (the ideal chain's ``h``).

    Returns:
        The three coefficients (see the module).
    """
    h4, h5, h6 = h[3], h[4], h[5]
    c = float(h4 @ h5) * float(h5 @ h6)
    return float(h4 @ h6) - c, float(h4 @ np.cross(h5, h6)), c


def wrist_cosines(coefficients: tuple[float, float, float],
                  q5: NDArray[np.float64]) -> NDArray[np.float64]:
    """The cosine of the angle between axes 4 and 6 at joint angles ``q5`` (rad).

    Args:
        coefficients: :func:`wrist_coefficients`.
        q5: (M,) angles of joint 5 (rad).

    Returns:
        (M,) cosines (1: parallel, -1: antiparallel).
    """
    a, b, c = coefficients
    return a * np.cos(q5) + b * np.sin(q5) + c


def family_rows(found: NDArray[np.bool_], cosines: NDArray[np.float64]) -> NDArray[np.intp]:
    """The rows (of 8 N branch rows) to search along: found, wrist within :data:`WRIST_ALIGNMENT` of
    aligned, and not the wrist partner (``k ^ 2``, the other root on the same circle) of a found
    branch searched already (the wrist-up one, ``k & 2 == 0``, searches for both).

    Args:
        found: (8 N,) the branches holding a solution.
        cosines: (8 N,) their :func:`wrist_cosines`.

    Returns:
        The row indices, ascending.
    """
    near = found & (cosines * cosines > np.cos(WRIST_ALIGNMENT) ** 2)
    by_pose = near.reshape(-1, 8)
    partner = by_pose[:, np.arange(8) ^ 2]
    wrist_down = (np.arange(8) & 2).astype(bool)
    return np.flatnonzero(by_pose & ~(wrist_down & partner))


def lateral_offset(h: NDArray[np.float64], p: NDArray[np.float64]) -> float:
    """The lateral shoulder offset (m) of an OPW chain: ``(p_12 + p_23 + p_34) . h_2`` (rotations
    about the parallel axes 2 and 3 keep it; zero: the wrist centre can reach axis 1).

    Args:
        h: (6, 3) unit joint axes at ``q = 0``.
        p: (7, 3) the chain's offsets (m).

    Returns:
        The offset (m).
    """
    return float((p[1] + p[2] + p[3]) @ h[1])


def wrist_centre_radii(h: NDArray[np.float64], p: NDArray[np.float64],
                       rotation_tool: NDArray[np.float64],
                       flange: NDArray[np.float64]) -> NDArray[np.float64]:
    """Distances (m) of the wrist centres ``c = p_target - R_target R_6T^T p_6T`` of flange poses
    from axis 1 (the line through ``p_01`` along ``h_1``).

    Args:
        h: (6, 3) unit joint axes at ``q = 0``.
        p: (7, 3) the chain's offsets (m; ``p_45 = p_56 = 0``).
        rotation_tool: ``R_6T`` (3, 3).
        flange: (N, 4, 4) flange poses in the base frame (m).

    Returns:
        (N,) the distances.
    """
    centre = flange[:, :3, 3] - flange[:, :3, :3] @ (rotation_tool.T @ p[6]) - p[0]
    return np.linalg.norm(centre - np.outer(centre @ h[0], h[0]), axis=1)


def shoulder_seeds(q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Seeds on the shoulder circles of branches: each ``q`` with ``q1 + d`` for ``d`` in
    :data:`FAMILY_TURNS` (the wrist left to Newton).

    Args:
        q: (R, 6) the branches' angles (rad).

    Returns:
        (R * len(FAMILY_TURNS), 6) seeds (rad), the turns of row r consecutive.
    """
    turns = np.array(FAMILY_TURNS)
    seeds = np.repeat(q, turns.size, axis=0).reshape(q.shape[0], turns.size, 6)
    seeds[:, :, 0] += turns
    return np.remainder(seeds + np.pi, 2.0 * np.pi).reshape(-1, 6) - np.pi


def family_seeds(q: NDArray[np.float64], cosines: NDArray[np.float64]) -> NDArray[np.float64]:
    """Seeds on the wrist circles of branches: each ``q`` with ``q4 + d`` and ``q6 - s d``, ``s``
    the sign of the cosine (parallel axes: the sum ``q4 + q6`` kept; antiparallel: the difference),
    for ``d`` in :data:`FAMILY_TURNS`.

    Args:
        q: (R, 6) the branches' angles (rad).
        cosines: (R,) their :func:`wrist_cosines`.

    Returns:
        (R * len(FAMILY_TURNS), 6) seeds (rad), the turns of row r consecutive.
    """
    turns = np.array(FAMILY_TURNS)
    seeds = np.repeat(q, turns.size, axis=0).reshape(q.shape[0], turns.size, 6)
    seeds[:, :, 3] += turns
    seeds[:, :, 5] -= np.sign(cosines)[:, None] * turns
    return np.remainder(seeds + np.pi, 2.0 * np.pi).reshape(-1, 6) - np.pi
