"""Parameter vector, measurement model and analytic Jacobian (against finite differences and
Pinocchio)."""

import numpy as np
import pytest

from powerball_pin.calibration.measurement_model import (
    MarkerMeasurementModel,
    marker_jacobian_pinocchio,
)
from powerball_pin.calibration.observations import MarkerObservations
from powerball_pin.calibration.parameters import CalibrationState, ParameterSpace, rotation_exp
from powerball_pin.calibration.synthetic import (
    ANGLE_STD,
    DEFAULT_CAMERA_POSE,
    DEFAULT_MARKER_OFFSETS,
    LENGTH_STD,
    SyntheticTruth,
    marker_positions,
)
from powerball_pin.model.dh_kinematics import positions_dh
from powerball_pin.model.model_file import default_model
from powerball_pin.model.perturbation import perturbed_model


@pytest.fixture
def setup():
    rng = np.random.default_rng(3)
    model = perturbed_model(default_model(), rng, LENGTH_STD, ANGLE_STD, distribution="gaussian")
    q = model.random_configurations(7, rng)
    state = CalibrationState(model.dh_table(), DEFAULT_CAMERA_POSE, DEFAULT_MARKER_OFFSETS[:2])
    positions = np.zeros((7, 2, 3))
    positions[2, 1] = np.nan  # one lost marker
    observations = MarkerObservations.from_arrays(q, positions, ["a", "b"])
    space = ParameterSpace(state, observations.marker_names)
    return model, q, state, observations, space


def test_pack_unpack_round_trip(setup):
    _, _, state, _, space = setup
    vector = space.pack(state)
    assert vector.shape == (24 + 6 + 6,)
    np.testing.assert_allclose(vector[24:27], 0.0, atol=1e-12)
    back = space.unpack(vector + np.r_[np.zeros(24), 0.1, -0.2, 0.3, np.zeros(9)])
    expected = DEFAULT_CAMERA_POSE[:3, :3] @ rotation_exp([0.1, -0.2, 0.3])
    np.testing.assert_allclose(back.transform_world_to_camera[:3, :3], expected, atol=1e-12)
    np.testing.assert_allclose(space.pack(back)[24:27], [0.1, -0.2, 0.3], atol=1e-12)
    assert space.names[5] == "d_2" and space.names[-1] == "marker_b_z"
    assert space.unit(space.index("alpha_3")) == "rad" and space.unit(space.index("a_2")) == "m"


def test_prediction_matches_independent_forward_kinematics(setup):
    model, q, state, observations, space = setup
    measurement = MarkerMeasurementModel(model, observations, space)
    assert measurement.residual_count == 3 * (7 * 2 - 1)
    truth = SyntheticTruth(model, DEFAULT_CAMERA_POSE, DEFAULT_MARKER_OFFSETS[:2], 0.0)
    expected = marker_positions(truth, q)[observations.valid]
    np.testing.assert_allclose(measurement.predict(state), expected, atol=1e-12)
    world = positions_dh(model, q, DEFAULT_MARKER_OFFSETS[0])
    np.testing.assert_allclose(
        measurement.predict_world(state)[measurement.marker_index == 0], world, atol=1e-12
    )


def test_analytic_jacobian_matches_central_differences(setup):
    model, _, state, observations, space = setup
    measurement = MarkerMeasurementModel(model, observations, space)
    vector = space.pack(state)
    vector[24:27] = [0.2, -0.1, 0.3]  # away from the reference so Jr(r) matters
    analytic = measurement.jacobian(vector)
    numeric = np.empty_like(analytic)
    step = 1e-6
    for j in range(space.size):
        e = np.zeros(space.size)
        e[j] = step
        numeric[:, j] = (measurement.residuals(vector + e) - measurement.residuals(vector - e)) / (
            2 * step
        )
    np.testing.assert_allclose(analytic, numeric, atol=1e-8)


def test_dh_columns_match_pinocchio_joint_placements_and_frame_jacobian(setup):
    model, q, state, observations, space = setup
    measurement = MarkerMeasurementModel(model, observations, space)
    analytic = measurement.jacobian(space.pack(state)).reshape(-1, 3, space.size)
    R_c = DEFAULT_CAMERA_POSE[:3, :3]
    for row in (0, 5):
        n, k = measurement.sample_index[row], measurement.marker_index[row]
        reference = marker_jacobian_pinocchio(model, q[n], DEFAULT_MARKER_OFFSETS[k])
        np.testing.assert_allclose(analytic[row, :, :24], R_c @ reference, atol=1e-10)


def test_observation_errors_name_the_problem():
    with pytest.raises(ValueError, match=r"shape \(N, 6\)"):
        MarkerObservations.from_arrays(np.zeros((4, 5)), np.zeros((4, 3)))
    with pytest.raises(ValueError, match="some but not all"):
        MarkerObservations.from_arrays(np.zeros((2, 6)), np.array([[0.0, np.nan, 1.0], [0, 0, 0]]))
    with pytest.raises(ValueError, match="sample 1"):
        MarkerObservations.from_arrays(np.array([[0.0] * 6, [np.nan] * 6]), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="DH table"):
        CalibrationState(np.full((6, 4), np.nan), np.eye(4), np.zeros((1, 3)))
