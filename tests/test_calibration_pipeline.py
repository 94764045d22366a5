"""End-to-end calibration on simulated robots with known truth."""

import math

import numpy as np
import pytest

from powerball_pin.calibration.circle_point_analysis import (
    CircleFitError,
    JointSegment,
    circle_point_analysis,
    fit_axis,
)
from powerball_pin.calibration.identifiability import NO_VELOCITY_REASON
from powerball_pin.calibration.observations import MarkerObservations
from powerball_pin.calibration.pipeline import CalibrationOptions, calibrate
from powerball_pin.calibration.synthetic import (
    ANGLE_STD,
    DEFAULT_CAMERA_POSE,
    DEFAULT_MARKER_OFFSETS,
    LENGTH_STD,
    SyntheticTruth,
    joint_by_joint_configurations,
    synthetic_observations,
)
from powerball_pin.model.dh_kinematics import joint_frame_transforms
from powerball_pin.model.kinematics import Kinematics
from powerball_pin.model.model_file import default_model
from powerball_pin.model.perturbation import perturbed_model

NOISE = 2e-4  # tracker noise per axis, metres
# The DH entries a position-only tracker cannot separate from the camera pose, the marker
# offsets or each other stay unperturbed in truth, so the estimated entries have one true value.
UNIDENTIFIABLE = [(0, 0), (0, 1), (2, 1), (5, 0), (5, 1), (5, 2), (5, 3)]
MASK = np.ones((6, 4), dtype=bool)
for _i, _c in UNIDENTIFIABLE:
    MASK[_i, _c] = False
START = np.array([0.3, -0.4, 0.6, 0.2, 0.5, 0.1])


def _random_poses_case(seed, count=1500, noise=NOISE, markers=2, mask=MASK):
    rng = np.random.default_rng(seed)
    nominal = default_model()
    truth = SyntheticTruth(
        perturbed_model(nominal, rng, LENGTH_STD, ANGLE_STD, distribution="gaussian", mask=mask),
        DEFAULT_CAMERA_POSE,
        DEFAULT_MARKER_OFFSETS[:markers],
        noise,
    )
    observations = synthetic_observations(
        truth, nominal.random_configurations(count, rng), rng, dropout=0.05
    )
    return nominal, truth, observations


def test_recovers_true_dh_within_three_sigma_and_reaches_noise_floor():
    nominal, truth, observations = _random_poses_case(11)
    result = calibrate(observations, nominal, CalibrationOptions(loss="linear"))
    assert result.start_method == "kabsch"
    # beta and compliance entries (not applicable, or not kept by the model selection) are listed
    # with reasons too
    assert {
        name
        for name in result.identifiability.fixed_reasons
        if not name.startswith(("beta_", "compliance_"))
    } == {
        "theta_offset_1",
        "d_1",
        "d_3",
        "theta_offset_6",
        "d_6",
        "a_6",
        "alpha_6",
        "delay_residual",
    }
    # random poses 10 ms apart are no continuous motion: no joint velocity, so no delay refinement
    assert result.delay_fixed_reason == NO_VELOCITY_REASON and result.samples_with_velocity == 0
    free = result.space.free[:24]
    error = (result.state.dh_table - truth.model.dh_table()).reshape(-1)[free]
    std = result.std[:24][free]
    assert np.all(np.abs(error) < 3 * std), np.round(error / std, 2)
    assert np.all(
        std < 1e-3
    )  # metres / radians: the fit is informative, not trivially within 3 sigma
    # camera and marker offsets too
    np.testing.assert_allclose(
        result.transform_world_to_camera[:3, 3], DEFAULT_CAMERA_POSE[:3, 3], atol=2e-3
    )
    floor = NOISE * math.sqrt(3)
    assert result.holdout_after.rms < 1.1 * floor
    assert result.holdout_before.rms > 3 * floor
    assert abs(result.sigma - NOISE) < 0.1 * NOISE
    assert not result.warnings
    # the calibrated model is a Pinocchio-loadable URDF with the same kinematics
    q = nominal.random_configurations(3, np.random.default_rng(0))
    np.testing.assert_allclose(Kinematics(result.model).transforms_frame_to_world(q),
                               joint_frame_transforms(result.model, q)[:, -1], atol=1e-9)


def test_fully_perturbed_robot_stays_physical_and_predicts_to_noise_floor():
    nominal, _truth, observations = _random_poses_case(5, mask=None)
    result = calibrate(observations, nominal)
    deviation = np.abs(result.state.dh_table - nominal.dh_table())
    assert (
        deviation[:, 1:3].max() < 0.02 and deviation[:, [0, 3]].max() < 0.05
    )  # never the thesis's d2 = -1.585 m
    assert result.holdout_after.rms < 1.1 * NOISE * math.sqrt(3)


@pytest.mark.parametrize("seed", range(20))
def test_converges_from_nominal_for_random_true_robots(seed):
    nominal, _truth, observations = _random_poses_case(100 + seed, count=400, markers=1, mask=None)
    result = calibrate(
        observations, nominal, CalibrationOptions(holdout_fraction=0.0, loss="linear")
    )
    assert result.solver.converged
    assert result.errors_after.rms < 1.15 * NOISE * math.sqrt(3)
    assert result.errors_after.rms < 0.5 * result.errors_before.rms


def test_outliers_do_not_break_the_robust_fit():
    nominal, _truth, observations = _random_poses_case(21, count=1200)
    positions = observations.positions.copy()
    rng = np.random.default_rng(4)
    hit = rng.random(positions.shape[:2]) < 0.03
    positions[hit] += rng.normal(scale=0.05, size=(hit.sum(), 3))  # 3 % gross reflections, 5 cm
    corrupted = MarkerObservations(
        observations.q, positions, observations.marker_names, observations.timestamps_ns
    )
    robust = calibrate(corrupted, nominal, CalibrationOptions(loss="soft_l1"))
    clean = calibrate(observations, nominal, CalibrationOptions(loss="soft_l1"))
    free = robust.space.free[:24]
    difference = np.abs(robust.state.dh_table - clean.state.dh_table).reshape(-1)[free]
    assert np.all(difference < 4 * clean.std[:24][free] + 1e-5)
    assert robust.outliers >= 0.8 * hit[observations.valid].sum()
    assert robust.sigma < 1.2 * NOISE


def test_joint_by_joint_sequence_uses_circle_point_analysis():
    rng = np.random.default_rng(8)
    nominal = default_model()
    truth = SyntheticTruth(
        perturbed_model(nominal, rng, LENGTH_STD, ANGLE_STD, distribution="gaussian", mask=MASK),
        DEFAULT_CAMERA_POSE,
        DEFAULT_MARKER_OFFSETS,
        NOISE,
    )
    q = joint_by_joint_configurations(nominal, start=START, samples_per_sweep=150)
    observations = synthetic_observations(truth, q, rng)
    result = calibrate(observations, nominal)
    assert result.start_method == "circle_point_analysis"
    assert result.holdout_after.rms < 1.1 * NOISE * math.sqrt(3)


def test_cpa_recovers_axis_directions_on_noise_free_data():
    rng = np.random.default_rng(2)
    nominal = default_model()
    truth = SyntheticTruth(
        perturbed_model(nominal, rng, LENGTH_STD, ANGLE_STD, distribution="gaussian"),
        DEFAULT_CAMERA_POSE,
        DEFAULT_MARKER_OFFSETS,
        0.0,
    )
    observations = synthetic_observations(
        truth, joint_by_joint_configurations(nominal, start=START), rng
    )
    cpa = circle_point_analysis(observations)
    assert sorted(cpa.axes) == [0, 1, 2, 3, 4, 5]
    frames = joint_frame_transforms(truth.model, START[None])[0]
    R_c, t_c = DEFAULT_CAMERA_POSE[:3, :3], DEFAULT_CAMERA_POSE[:3, 3]
    for j, axis in cpa.axes.items():
        true_direction = R_c @ frames[j, :3, 2]
        angle = math.degrees(math.acos(min(1.0, float(axis.direction @ true_direction))))
        assert angle < 0.1, (j, angle)
        true_point = R_c @ frames[j, :3, 3] + t_c  # the fitted centre lies on the true axis line
        offset = axis.point - true_point
        assert np.linalg.norm(offset - (offset @ true_direction) * true_direction) < 1e-6


def test_cpa_refuses_a_segment_without_enough_rotation():
    rng = np.random.default_rng(2)
    nominal = default_model()
    truth = SyntheticTruth(nominal, DEFAULT_CAMERA_POSE, DEFAULT_MARKER_OFFSETS[:1], 0.0)
    q = joint_by_joint_configurations(nominal, start=START, amplitude=math.radians(2))
    observations = synthetic_observations(truth, q, rng)
    with pytest.raises(CircleFitError, match=r"joint 1: the segment rotates only 4\.00 deg"):
        circle_point_analysis(observations, require=(0,))
    with pytest.raises(CircleFitError, match="seen in 3 samples"):
        fit_axis(observations.subset(np.arange(3)), JointSegment(0, 0, 3, 1.0))


def test_bad_inputs_give_clear_errors():
    nominal, _truth, observations = _random_poses_case(1, count=200, markers=1)
    with pytest.raises(
        ValueError, match=r"too little data: 10 poses x .* measure at least \d+ poses of 1 point"
    ):
        calibrate(observations.subset(np.arange(10)), nominal)
    q = observations.q.copy()
    q[:, 3] = 0.4
    with pytest.raises(ValueError, match=r"joint 4 \(range 0.00 deg\) never moved"):
        calibrate(MarkerObservations(q, observations.positions, observations.marker_names), nominal)
    lost = np.full_like(observations.positions, np.nan)
    with pytest.raises(ValueError, match="all markers were lost"):
        calibrate(MarkerObservations(observations.q, lost, observations.marker_names), nominal)
    with pytest.raises(ValueError, match="loss must be one of"):
        CalibrationOptions(loss="l2")
