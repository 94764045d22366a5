"""Checking a plan on a simulated arm: calibrate from the planned poses, score on held-out poses.

The true arm is the nominal one with Gaussian DH errors (the calibration's synthetic sizes,
:data:`powerball_pin.calibration.synthetic.LENGTH_STD` and ``ANGLE_STD``) on the DH entries the
plan estimates (the entries the identifiability analysis fixes keep their nominal values, so the
truth is a point of the plan's parameter space and the estimation errors can be compared with the
predicted sigmas), optionally joint compliances and Hayati betas. Its markers are seen by the
calibration's synthetic tracker (:func:`powerball_pin.calibration.synthetic.marker_positions`, at
the deflected angles ``q - C g(q)`` of :func:`powerball_pin.model.gravity.deflected_configuration`)
with Gaussian noise; :func:`powerball_pin.calibration.pipeline.calibrate` fits them with explicit
terms (no automatic selection), all samples for training. The held-out RMS is the RMS distance
between the calibrated model's prediction and the true (noise-free) marker positions at held-out
poses, the accuracy the calibration gives (a tracker measuring it adds its own noise in
quadrature).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..calibration.measurement_model import MarkerMeasurementModel
from ..calibration.observations import MarkerObservations
from ..calibration.parameters import CalibrationState
from ..calibration.pipeline import calibrate
from ..calibration.result import CalibrationOptions
from ..calibration.synthetic import ANGLE_STD, LENGTH_STD, SyntheticTruth, marker_positions
from ..model.gravity import deflected_configuration
from ..model.perturbation import perturbed_model
from ..model.robot_model import DH_PARAMETER_NAMES, RobotModel
from .design import marker_names


def simulated_arm(nominal: RobotModel, rng: np.random.Generator, free_names: list[str],
                  compliance: ArrayLike | None = None, beta: ArrayLike | None = None,
                  ) -> RobotModel:
    """A true arm for a plan: Gaussian DH errors on the DH entries in ``free_names``.

    Args:
        nominal: the nominal robot.
        rng: the random generator (one (6, 4) draw).
        free_names: the plan's free parameter names (``d_3``, ...).
        compliance: (6,) true joint compliances, rad/Nm, or None (the nominal's).
        beta: (6,) true Hayati betas, rad, or None (the nominal's).

    Returns:
        The true model.
    """
    names = set(free_names)
    mask = np.array([[f"{column}_{i + 1}" in names for column in DH_PARAMETER_NAMES]
                     for i in range(nominal.dof)])
    true = perturbed_model(nominal, rng, LENGTH_STD, ANGLE_STD, distribution="gaussian",
                           mask=mask)
    if compliance is not None:
        true = true.with_compliances(compliance)
    if beta is not None:
        true = true.with_betas(beta)
    return true


@dataclass(frozen=True)
class SimulatedCalibration:
    """One simulated campaign: the held-out RMS (m) of the calibrated model against the truth,
    the free parameter names of the fit and its estimation errors (estimate - truth, SI)."""

    holdout_rms_m: float
    names: list[str]
    errors: NDArray[np.float64]


def calibration_options(terms: tuple[str, ...]) -> CalibrationOptions:
    """Calibration options with the plan's explicit terms, for static poses.

    Args:
        terms: the plan's terms.

    Returns:
        Options: beta on/none and compliance all/none as the terms say, no delay, Kabsch start,
        no internal hold-out (every pose trains), plain least squares.
    """
    return CalibrationOptions(beta="on" if "beta" in terms else "none",
                              compliance="all" if "compliance" in terms else "none",
                              estimate_delay=False, start="kabsch", holdout_fraction=0.0,
                              loss="linear")


def calibrate_simulated(nominal: RobotModel, true_model: RobotModel, q: ArrayLike,
                        q_held_out: ArrayLike, marker_offsets: ArrayLike,
                        transform_world_to_camera: ArrayLike, noise_std: float,
                        rng: np.random.Generator, terms: tuple[str, ...]) -> SimulatedCalibration:
    """Simulate measuring ``q`` on ``true_model``, calibrate, score on ``q_held_out``.

    Args:
        nominal: the model the calibration starts from.
        true_model: the simulated arm.
        q: (N, 6) the campaign's poses, rad.
        q_held_out: (H, 6) held-out poses, rad.
        marker_offsets: (K, 3) true marker offsets, m in the flange frame.
        transform_world_to_camera: (4, 4) the true tracker pose, m.
        noise_std: tracker noise per axis, m.
        rng: the noise generator.
        terms: the plan's terms (explicit calibration terms).

    Returns:
        The :class:`SimulatedCalibration`.
    """
    offsets = np.asarray(marker_offsets, dtype=float)
    camera = np.asarray(transform_world_to_camera, dtype=float)
    truth = SyntheticTruth(true_model, camera, offsets, noise_std)
    names = marker_names(offsets.shape[0])
    q = np.asarray(q, dtype=float)
    observed = marker_positions(truth, deflected_configuration(true_model, q), rng)
    result = calibrate(MarkerObservations(q, observed, names), nominal, calibration_options(terms))
    q_test = np.asarray(q_held_out, dtype=float)
    test = MarkerObservations(q_test, marker_positions(truth, deflected_configuration(
        true_model, q_test)), names)
    errors = MarkerMeasurementModel(nominal, test, result.space).errors(result.vector)
    true_vector = result.space.pack(CalibrationState(
        true_model.dh_table(), camera, offsets, beta=true_model.betas(),
        compliance=true_model.compliances()))
    free = result.space.free
    return SimulatedCalibration(float(np.sqrt(np.mean(np.sum(errors**2, axis=1)))),
                                result.space.free_names, (result.vector - true_vector)[free])
