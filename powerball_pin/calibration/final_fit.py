"""Stage 4 of the calibration (**fit**): the chosen model fitted to all samples, with the gravity
torques recomputed at the estimate, and the uncertainty of the result.

The measurement model keeps g(q) fixed during a solve (:mod:`.measurement_model`); the outer
iteration here recomputes it on the calibrated geometry (the nominal inertials and payload, or the
lumped masses of the nominal lengths for effective compliances) and refits from the last estimate,
until every estimated compliance moves by less than its standard deviation (at most
:data:`GRAVITY_ITERATIONS`). The torque change of a calibrated geometry is second order in the DH
errors, so one or two iterations suffice; the calibrated model's own ``gravity`` then gives the
torques the compliances were fitted with. Covariance ``sigma^2 (J^T J)^-1`` over the inliers
(residual points within ``outlier_sigma`` robust sigmas).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..model.robot_model import RobotModel
from .calibrated_model import calibrated_model
from .measurement_model import MarkerMeasurementModel, gravity_torques_for, mass_model_for
from .observations import MarkerObservations
from .result import CalibrationOptions
from .robust_fit import robust_fit
from .selection_stage import Progress, Selected
from .solvers import SolverResult
from .validation import covariance_from_normal, robust_sigma

GRAVITY_ITERATIONS = 5
"""Outer iterations of the final fit with g(q) recomputed at the estimate, at most."""


@dataclass
class Final:
    """The final fit on all samples: estimate, covariance, inliers, the torques it used."""

    solver: SolverResult
    vector: NDArray[np.float64]
    residuals: NDArray[np.float64]
    covariance: NDArray[np.float64]
    sigma: float
    std: NDArray[np.float64]
    inliers: NDArray[np.bool_]
    normal_all: NDArray[np.float64]
    measurement: MarkerMeasurementModel
    torques: NDArray[np.float64] | None
    gravity_iterations: int


def _uncertainty(measurement: MarkerMeasurementModel, vector: NDArray[np.float64],
                 options: CalibrationOptions) -> tuple:
    """Residuals, inliers, covariance, sigma and the standard deviations at ``vector``."""
    residuals = measurement.residuals(vector)
    sigma_robust = robust_sigma(residuals)
    norms = np.linalg.norm(residuals.reshape(-1, 3), axis=1)
    inliers = norms <= options.outlier_sigma * max(sigma_robust, 1e-12) * math.sqrt(3)
    inlier_rows = np.repeat(inliers, 3)
    normal, _ = measurement.normal_equations(vector, weights=inlier_rows.astype(float))
    cov, sigma = covariance_from_normal(normal, float(np.sum(residuals[inlier_rows] ** 2)),
                                        int(inlier_rows.sum()))
    std = np.full(measurement.space.size, np.nan)
    std[measurement.space.free] = np.sqrt(np.diag(cov))
    return residuals, inliers, normal, cov, sigma, std


def fit(observations: MarkerObservations, selected: Selected,
        torques: NDArray[np.float64] | None, nominal: RobotModel, options: CalibrationOptions,
        progress: Progress | None) -> Final:
    """Stage 4: the chosen model fitted to all samples, g(q) recomputed at the estimate.

    With compliances estimated, each outer iteration recomputes g(q) on the calibrated geometry
    (the nominal inertials, or the lumped masses of the nominal lengths) and refits, until every
    compliance moves by less than its standard deviation (at most :data:`GRAVITY_ITERATIONS`).

    Args:
        observations: all samples.
        selected: stage 3's chosen space and training fit.
        torques: g(q) (N, 6) N m at the nominal model (stage 2), or None.
        nominal: the nominal model.
        options: the loss, ``outlier_sigma``.
        progress: progress lines, or None.

    Returns:
        :class:`Final`.

    Raises:
        CalibrationError: a fit that cannot be done, a rank-deficient Jacobian at the solution.
    """
    space = selected.space
    part = space.compliance_slice
    estimated = part is not None and bool(space.free[part].any())
    mass = None if nominal.has_inertials else mass_model_for(nominal)
    vector, iterations = selected.training_fit.vector, 0
    while True:
        measurement = MarkerMeasurementModel(nominal, observations, space, torques)
        label = "final fit" + (f", g(q) at the estimate ({iterations})" if iterations else "")
        solver, _ = robust_fit(measurement, vector, options, progress, label,
                               scale=selected.scale)
        moved = None if iterations == 0 else np.abs(solver.vector - vector)
        vector = solver.vector
        residuals, inliers, normal, cov, sigma, std = _uncertainty(measurement, vector, options)
        if not estimated or iterations >= GRAVITY_ITERATIONS or (
            moved is not None and np.all(moved[part][space.free[part]]
                                         < std[part][space.free[part]])
        ):
            break
        model = calibrated_model(nominal, space.unpack(vector), observations.marker_names, mass)
        torques = gravity_torques_for(model, observations.q)
        iterations += 1
    normal_all = normal if inliers.all() else measurement.normal_equations(vector)[0]
    return Final(solver, vector, residuals, cov, sigma, std, inliers, normal_all, measurement,
                 torques, iterations)
