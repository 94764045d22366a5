"""The one least-squares solver (our Levenberg-Marquardt on chunked normal equations) against
scipy's.

``scipy.optimize.least_squares`` (trust-region reflective on the full analytic
Jacobian) is the independent reference: both must reach the same optimum, with
the plain and with a robust loss.
"""

import math

import numpy as np
import pytest
from scipy.optimize import least_squares

from powerball_pin.calibration.measurement_model import MarkerMeasurementModel
from powerball_pin.calibration.parameters import CalibrationState, ParameterSpace
from powerball_pin.calibration.solvers import levenberg_marquardt
from powerball_pin.calibration.synthetic import (
    DEFAULT_CAMERA_POSE,
    DEFAULT_MARKER_OFFSETS,
    SyntheticTruth,
    synthetic_observations,
)
from powerball_pin.model.model_file import default_model
from powerball_pin.model.perturbation import perturbed_model


def scipy_reference(
    measurement: MarkerMeasurementModel, start: np.ndarray, loss: str, f_scale: float
) -> np.ndarray:
    space = measurement.space
    free = space.free

    def fun(x):
        return measurement.residuals(space.expand(x, start))

    def jac(x):
        return measurement.jacobian(space.expand(x, start))[:, free]

    result = least_squares(
        fun,
        start[free],
        jac=jac,
        method="trf",
        x_scale="jac",
        loss=loss,
        f_scale=f_scale,
        xtol=1e-12,
        ftol=1e-12,
        gtol=1e-12,
        tr_solver="exact",
    )
    return space.expand(result.x, start)


@pytest.mark.parametrize("loss", ["linear", "soft_l1"])
def test_levenberg_marquardt_reaches_the_scipy_optimum(loss):
    rng = np.random.default_rng(11)
    nominal = default_model()
    true = perturbed_model(nominal, rng, 0.002, math.radians(0.2), distribution="gaussian")
    truth = SyntheticTruth(true, DEFAULT_CAMERA_POSE, DEFAULT_MARKER_OFFSETS[:2], 1e-4)
    observations = synthetic_observations(truth, nominal.random_configurations(120, rng), rng)
    state = CalibrationState(nominal.dh_table(), DEFAULT_CAMERA_POSE, DEFAULT_MARKER_OFFSETS[:2])
    space = ParameterSpace(state, observations.marker_names)
    free = np.ones(space.size, dtype=bool)
    for name in ("theta_offset_1", "d_1", "d_3", "theta_offset_6", "d_6", "a_6", "alpha_6"):
        free[space.index(name)] = (
            False  # absorbed by the camera pose, the markers and the parallel axes
        )
    space = space.with_free(free)
    measurement = MarkerMeasurementModel(
        nominal, observations, space, chunk_size=50
    )  # several chunks
    start = space.pack(state)
    ours = levenberg_marquardt(measurement, start, loss, 3e-4, max_iterations=200, tolerance=1e-12,
                               cost_tolerance=1e-14)
    reference = scipy_reference(measurement, start, loss, 3e-4)
    assert ours.converged
    np.testing.assert_allclose(ours.vector, reference, atol=2e-8)
    assert np.sqrt(np.mean(measurement.residuals(ours.vector) ** 2)) < 2e-4
