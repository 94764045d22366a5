"""Held-out validation and parameter uncertainty.

Held-out split by time blocks: the samples are cut into ``blocks`` contiguous
blocks and every ``round(1/fraction)``-th block is held out, so the test data
are not neighbours of training samples yet every motion segment is represented
in training. Covariance of the free parameters: ``sigma^2 (J^T J)^-1`` with
``sigma^2 = |r|^2 / (m - p)`` over the inlier residuals at the solution.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import CalibrationError


def time_block_split(sample_count: int, fraction: float = 0.2, blocks: int = 50,
                     min_block: int = 10) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Held-out split by time blocks.

    Args:
        sample_count: N samples in time order.
        fraction: share held out, in [0, 1) (0 = none).
        blocks: contiguous time blocks (at most N / ``min_block``); of every
            ``round(1 / fraction)`` consecutive blocks the middle one is held out, so every
            stretch of the trajectory keeps training samples.
        min_block: the fewest items of a block (10 samples of a continuous run; 1 when the
            items are whole poses, which share no error with their neighbours).

    Returns:
        (training indices, held-out indices), sorted.

    Raises:
        CalibrationError: ``fraction`` outside [0, 1).
    """
    if not 0.0 <= fraction < 1.0:
        raise CalibrationError(f"held-out fraction must be in [0, 1), got {fraction}")
    indices = np.arange(sample_count)
    if fraction == 0.0:
        return indices, indices[:0]
    blocks = max(1, min(blocks, sample_count // max(min_block, 1)))
    block_of = (indices * blocks) // sample_count
    step = max(2, round(1.0 / fraction))
    held = (block_of % step) == (step // 2)
    return indices[~held], indices[held]


@dataclass(frozen=True)
class ErrorStatistics:
    """Position errors |measured - predicted| over the seen markers (metres)."""

    rms: float
    maximum: float
    mean: float
    count: int

    @classmethod
    def of(cls, errors: NDArray[np.float64]) -> ErrorStatistics:
        """Statistics of position errors.

        Args:
            errors: (V, 3) or flat (3V,) errors, m.

        Returns:
            RMS, maximum and mean of the error norms (m) and their count; NaN without errors.
        """
        norms = np.linalg.norm(np.asarray(errors).reshape(-1, 3), axis=1)
        if norms.size == 0:
            return cls(float("nan"), float("nan"), float("nan"), 0)
        return cls(
            float(np.sqrt(np.mean(norms**2))),
            float(norms.max()),
            float(norms.mean()),
            int(norms.size),
        )

    def to_dict(self) -> dict:
        """The statistics as JSON types.

        Returns:
            ``rms_m``, ``max_m``, ``mean_m`` (m) and ``points``.
        """
        return {"rms_m": self.rms, "max_m": self.maximum, "mean_m": self.mean, "points": self.count}


def robust_sigma(residuals: NDArray[np.float64]) -> float:
    """Per-component noise estimate 1.4826 median |r - median r| (MAD scaled to a Gaussian sigma).

    Args:
        residuals: flat residuals, m.

    Returns:
        sigma, m.
    """
    residuals = np.asarray(residuals, dtype=float).reshape(-1)
    return float(1.4826 * np.median(np.abs(residuals - np.median(residuals))))


def covariance(J: NDArray[np.float64], residuals: NDArray[np.float64],
               ) -> tuple[NDArray[np.float64], float]:
    """Parameter covariance sigma^2 (J^T J)^-1 from the Jacobian.

    Args:
        J: (M, P) Jacobian at the solution.
        residuals: (M,) at the solution, m.

    Returns:
        (covariance (P, P), sigma m) with sigma^2 = |r|^2 / (M - P).

    Raises:
        CalibrationError: see :func:`covariance_from_normal`.
    """
    return covariance_from_normal(J.T @ J, float(residuals @ residuals), J.shape[0])


def covariance_from_normal(
    normal: NDArray[np.float64],
    residual_sum_squares: float,
    residual_count: int,
) -> tuple[NDArray[np.float64], float]:
    """Parameter covariance sigma^2 (J^T J)^-1 from the normal matrix.

    Args:
        normal: J^T J (P, P).
        residual_sum_squares: |r|^2, m^2.
        residual_count: M, the number of residuals.

    Returns:
        (covariance (P, P), sigma m) with sigma^2 = |r|^2 / (M - P), the inverse taken on the
        column-scaled matrix.

    Raises:
        CalibrationError: M <= P, or the scaled matrix is singular (eigenvalue ratio < 1e-14).
    """
    m, p = residual_count, normal.shape[0]
    if m <= p:
        raise CalibrationError(f"covariance needs more residuals ({m}) than parameters ({p})")
    sigma2 = residual_sum_squares / (m - p)
    scale = np.sqrt(np.maximum(np.diag(normal), 1e-300))
    eigenvalues, eigenvectors = np.linalg.eigh(normal / np.outer(scale, scale))
    if eigenvalues[0] <= eigenvalues[-1] * 1e-14:
        raise CalibrationError(
            "the Jacobian is rank deficient at the solution; parameter covariance is undefined"
        )
    cov = (eigenvectors / eigenvalues) @ eigenvectors.T / np.outer(scale, scale) * sigma2
    return cov, float(np.sqrt(sigma2))
