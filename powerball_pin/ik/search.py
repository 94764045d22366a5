"""General 6R IK: every solution by a vectorised multi-start damped Newton over a fixed seed set.

A general 6R arm (no spherical wrist, no three parallel axes) has up to 16
solutions, the roots of a degree-16 polynomial (Raghavan and Roth). Here they
are found numerically: the seeds are the closed-form branches of the nearest
ideal model of each closed-form class (:func:`powerball_pin.ik.chain.nearest_ideal_model`)
plus :data:`SEED_COUNT` fixed quasi-random configurations (a Halton sequence
over [-pi, pi]^6, the same for every call); all of them are refined at once by
:func:`powerball_pin.ik.refine.refine` to 1e-13, and the converged ones are
merged when every joint agrees within :data:`MERGE_TOLERANCE`.

Known limits: the result is complete only with high probability, not by
construction: a solution whose basin of attraction holds none of the seeds is
missed (the test suite measures how often against ik-geo on random arms);
near a singularity two solutions closer than the merge tolerance count as
one. Codes are ``"g01"`` .. ``"g16"`` in lexicographic order of the angles
(they carry no shoulder/elbow/wrist meaning for a general arm).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from .refine import POLISH_TOLERANCE, ChainKinematics, refine

SEED_COUNT = 512
"""Quasi-random seeds per pose."""

MAX_SOLUTIONS = 16
MERGE_TOLERANCE = 1e-6
"""Converged seeds closer than this (rad, every joint, modulo 2 pi) are one solution."""

SEARCH_ITERATIONS = 60

GENERAL_TOPOLOGIES: tuple[str, ...] = tuple(f"g{i:02d}" for i in range(1, MAX_SOLUTIONS + 1))


def _radical_inverse(index: int, base: int) -> float:
    result, fraction = 0.0, 1.0 / base
    while index:
        result += (index % base) * fraction
        index //= base
        fraction /= base
    return result


@lru_cache(maxsize=1)
def halton_seeds(count: int = SEED_COUNT) -> NDArray[np.float64]:
    """(count, 6) Halton points (bases 2, 3, 5, 7, 11, 13) scaled to [-pi, pi]."""
    bases = (2, 3, 5, 7, 11, 13)
    points = np.array([[_radical_inverse(i + 1, b) for b in bases] for i in range(count)])
    return (2.0 * points - 1.0) * np.pi


def wrapped_difference(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.abs(np.remainder(a - b + np.pi, 2.0 * np.pi) - np.pi)


def search(
    kinematics: ChainKinematics,
    target: NDArray[np.float64],
    extra_seeds: NDArray[np.float64] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Distinct solutions (K, 6) in [-pi, pi] (K <= 16, lexicographic order) of the flange pose
    ``target`` (4, 4) for the chain, with their position (m) and rotation (rad) errors."""
    seeds = halton_seeds()
    if extra_seeds is not None and len(extra_seeds):
        seeds = np.concatenate([extra_seeds, seeds])
    result = refine(
        kinematics,
        target[None],
        seeds,
        POLISH_TOLERANCE,
        POLISH_TOLERANCE,
        SEARCH_ITERATIONS,
        stall_iterations=SEARCH_ITERATIONS,
    )
    found = result.converged
    q = np.remainder(result.q[found] + np.pi, 2.0 * np.pi) - np.pi
    position, rotation = result.position_error[found], result.rotation_error[found]
    keep: list[int] = []
    for i in range(q.shape[0]):
        if not any(wrapped_difference(q[i], q[j]).max() < MERGE_TOLERANCE for j in keep):
            keep.append(i)
    q, position, rotation = q[keep], position[keep], rotation[keep]
    order = np.lexsort(q.T[::-1])[:MAX_SOLUTIONS]
    return q[order], position[order], rotation[order]
