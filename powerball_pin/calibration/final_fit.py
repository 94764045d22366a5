"""Stage 4 of the calibration (**fit**): the chosen model fitted to all samples, with the gravity
torques recomputed at the estimate, and the uncertainty of the result.

The measurement model keeps g(q) fixed during a solve (:mod:`.measurement_model`); the outer
iteration here (:func:`converged_fit`: the chosen model's training fit, so the held-out scores see
the torques of the estimate they score, then the final fit on all samples) recomputes it on the
calibrated geometry (the nominal inertials and payload, or the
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
from .parameters import ParameterSpace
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


def _compliance_estimated(space: ParameterSpace) -> bool:
    part = space.compliance_slice
    return part is not None and bool(space.free[part].any())


def _torques_at(nominal: RobotModel, space: ParameterSpace, vector: NDArray[np.float64],
                observations: MarkerObservations) -> NDArray[np.float64]:
    """g(q) of ``observations`` on the geometry of ``vector`` (nominal or lumped inertials)."""
    mass = None if nominal.has_inertials else mass_model_for(nominal)
    model = calibrated_model(nominal, space.unpack(vector), observations.marker_names, mass)
    return gravity_torques_for(model, observations.q)


def converged_fit(nominal: RobotModel, observations: MarkerObservations, space: ParameterSpace,
                  vector: NDArray[np.float64], torques: NDArray[np.float64] | None,
                  options: CalibrationOptions, progress: Progress | None, label: str,
                  scale: float | None) -> tuple[SolverResult, MarkerMeasurementModel,
                                                NDArray[np.float64] | None, int, tuple]:
    """A fit whose gravity torques are those of its own estimate (the module docstring).

    Args:
        nominal: the nominal model (inertials).
        observations: the samples.
        space: the parameter space (compliances free or not).
        vector: the start.
        torques: g(q) (N, 6) N m of the first solve, or None.
        options: the loss, ``outlier_sigma``.
        progress: progress lines, or None.
        label: the fit's name in the progress lines.
        scale: the robust loss scale (m), or None.

    Returns:
        (the solver result, its measurement model, the torques it used, the outer iterations,
        (residuals, inliers, normal matrix, covariance, sigma, standard deviations) at the
        estimate).

    Raises:
        CalibrationError: a fit that cannot be done, a rank-deficient Jacobian at the solution.
    """
    part = space.compliance_slice
    estimated = _compliance_estimated(space)
    iterations = 0
    while True:
        measurement = MarkerMeasurementModel(nominal, observations, space, torques)
        solver, _ = robust_fit(measurement, vector, options, progress,
                               label + (f", g(q) at the estimate ({iterations})"
                                        if iterations else ""), scale=scale)
        moved = None if iterations == 0 else np.abs(solver.vector - vector)
        vector = solver.vector
        uncertainty = _uncertainty(measurement, vector, options)
        if not estimated or iterations >= GRAVITY_ITERATIONS:
            break
        assert part is not None
        free = space.free[part]
        if moved is not None and np.all(moved[part][free] < uncertainty[5][part][free]):
            break
        torques = _torques_at(nominal, space, vector, observations)
        iterations += 1
    return solver, measurement, torques, iterations, uncertainty


def training_fit_at_gravity(selected: Selected, observations: MarkerObservations,
                            torques: NDArray[np.float64] | None, nominal: RobotModel,
                            options: CalibrationOptions, progress: Progress | None,
                            ) -> NDArray[np.float64] | None:
    """The chosen model's training fit with g(q) at its own estimate (in place), and the torques of
    that estimate at every sample (for the held-out scores and the start of the final fit).

    Args:
        selected: stage 3 (its ``training_fit`` is replaced when compliances are estimated).
        observations: all samples.
        torques: g(q) (N, 6) N m at the nominal model, or None.
        nominal: the nominal model.
        options: the loss, ``outlier_sigma``.
        progress: progress lines, or None.

    Returns:
        g(q) (N, 6) N m at the training estimate (``torques`` when no compliance is estimated).

    Raises:
        CalibrationError: a fit that cannot be done.
    """
    space = selected.space
    if not _compliance_estimated(space) or torques is None:
        return torques
    rows = selected.training
    solver, _, _, _, _ = converged_fit(nominal, observations.subset(rows), space,
                                       selected.training_fit.vector, torques[rows], options,
                                       progress, "training fit", selected.scale)
    selected.training_fit = solver
    return _torques_at(nominal, space, solver.vector, observations)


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
        torques: g(q) (N, 6) N m at the training estimate (:func:`training_fit_at_gravity`), or
            None.
        nominal: the nominal model.
        options: the loss, ``outlier_sigma``.
        progress: progress lines, or None.

    Returns:
        :class:`Final`.

    Raises:
        CalibrationError: a fit that cannot be done, a rank-deficient Jacobian at the solution.
    """
    solver, measurement, torques, iterations, uncertainty = converged_fit(
        nominal, observations, selected.space, selected.training_fit.vector, torques, options,
        progress, "final fit", selected.scale)
    residuals, inliers, normal, cov, sigma, std = uncertainty
    vector = solver.vector
    normal_all = normal if inliers.all() else measurement.normal_equations(vector)[0]
    return Final(solver, vector, residuals, cov, sigma, std, inliers, normal_all, measurement,
                 torques, iterations)
