"""A calibration of a simulated Powerball whose true parameters are known, shared by the tests of
what a calibration prints and draws (summary, plot workers)."""

from __future__ import annotations

import numpy as np

from powerball_pin.calibration.pipeline import CalibrationResult, calibrate
from powerball_pin.calibration.synthetic import (
    ANGLE_STD,
    DEFAULT_CAMERA_POSE,
    DEFAULT_MARKER_OFFSETS,
    LENGTH_STD,
    SyntheticTruth,
    joint_by_joint_configurations,
    synthetic_observations,
)
from powerball_pin.model.model_file import default_model
from powerball_pin.model.perturbation import perturbed_model


def joint_by_joint_calibration(seed: int, samples_per_sweep: int) -> CalibrationResult:
    """Calibrate the default model against a Gaussian perturbation of it (calibration-sized
    errors), observed by the default camera and markers with 0.1 mm noise along a joint-by-joint
    sweep of ``samples_per_sweep`` samples per joint."""
    rng = np.random.default_rng(seed)
    nominal = default_model()
    truth = SyntheticTruth(perturbed_model(nominal, rng, LENGTH_STD, ANGLE_STD,
                                           distribution="gaussian"),
                           DEFAULT_CAMERA_POSE, DEFAULT_MARKER_OFFSETS, 1e-4)
    q = joint_by_joint_configurations(nominal, start=np.array([0, 0.5, 1.0, 0, 0.8, 0]),
                                      samples_per_sweep=samples_per_sweep)
    return calibrate(synthetic_observations(truth, q, rng), nominal)
