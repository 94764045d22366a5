"""Pinocchio (through the generated URDF) against the independent NumPy DH chain."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import perturbed_model

from powerball_pin import Kinematics, forward_kinematics_dh
from powerball_pin.model.dh_kinematics import dh_transform, joint_frame_transforms, positions_dh
from powerball_pin.model.transforms import rotation_x, rotation_z

CONFIGURATIONS = 10_000


def _compare_all_frames(model, rng, frames):
    kinematics = Kinematics(model)
    q = model.random_configurations(CONFIGURATIONS, rng)
    for frame in frames:
        reference = forward_kinematics_dh(model, q, frame=frame)
        pinocchio = kinematics.transforms_frame_to_world(q, frame=frame)
        assert np.abs(pinocchio - reference).max() < 1e-12, frame


def test_nominal_powerball_pinocchio_equals_dh(nominal_model):
    _compare_all_frames(nominal_model, np.random.default_rng(1), ["dh_flange"])


def test_perturbed_model_pinocchio_equals_dh(nominal_model):
    rng = np.random.default_rng(2)
    model = perturbed_model(nominal_model, rng)
    assert np.all(model.dh_table() != nominal_model.dh_table())
    _compare_all_frames(model, rng, ["dh_flange", "tool", "marker_1"])


def test_second_robot_pinocchio_equals_dh(ur5_model):
    _compare_all_frames(ur5_model, np.random.default_rng(3), ["dh_flange", "tool"])


def test_dh_transform_is_eq_4_1():
    theta, d, a, alpha = 0.3, 0.2, -0.1, 1.1
    translation_z = np.eye(4)
    translation_z[2, 3] = d
    translation_x = np.eye(4)
    translation_x[0, 3] = a
    rz, rx = np.eye(4), np.eye(4)
    rz[:3, :3] = rotation_z(theta)
    rx[:3, :3] = rotation_x(alpha)
    np.testing.assert_allclose(
        dh_transform(theta, d, a, alpha), rz @ translation_z @ translation_x @ rx, atol=1e-15
    )


def test_thesis_table_4_2_example(nominal_model):
    """Table 4.2 angles give the 0T6 printed under it (mm there; angles rounded to 3 decimals)."""
    q = [-1.950, -0.717, -2.081, 2.575, 1.634, 0.938]
    thesis_rotation = np.array(
        [[-0.834, -0.118, -0.538], [-0.200, 0.975, 0.095], [0.514, 0.187, -0.837]]
    )
    thesis_position_mm = np.array([-65.739, -56.379, 468.762])
    pose = Kinematics(nominal_model).transform_frame_to_world(q)
    np.testing.assert_allclose(pose[:3, :3], thesis_rotation, atol=2e-3)
    np.testing.assert_allclose(pose[:3, 3] * 1000, thesis_position_mm, atol=0.2)


def test_zero_configuration_geometry(nominal_model):
    """At q = 0 the Powerball stands straight up: flange at d1 + a2 + d4 + d6 on z."""
    pose = forward_kinematics_dh(nominal_model, np.zeros(6))
    np.testing.assert_allclose(pose[:3, 3], [0, 0, 0.205 + 0.350 + 0.305 + 0.075], atol=1e-15)


def test_joint_frames_and_positions_consistent(nominal_model):
    rng = np.random.default_rng(4)
    model = perturbed_model(nominal_model, rng)
    q = model.random_configurations(50, rng)
    frames = joint_frame_transforms(model, q)
    np.testing.assert_allclose(frames[:, -1], forward_kinematics_dh(model, q), atol=1e-15)
    point = np.array([0.01, -0.02, 0.1])
    expected = (frames[:, -1] @ np.append(point, 1.0))[:, :3]
    np.testing.assert_allclose(positions_dh(model, q, point), expected, atol=1e-15)
    placements = Kinematics(model).joint_placements(q[0])
    np.testing.assert_allclose(placements[:, :3, 2], frames[0, :-1, :3, 2], atol=1e-12)
    np.testing.assert_allclose(placements[:, :3, 3], frames[0, :-1, :3, 3], atol=1e-12)


def _numerical_twist(kinematics, q, frame, step=1e-6):
    """Central differences of FK: columns [v; omega] with world axes at the frame origin."""
    jacobian = np.zeros((6, q.size))
    for j in range(q.size):
        dq = np.zeros(q.size)
        dq[j] = step
        plus = kinematics.transform_frame_to_world(q + dq, frame)
        minus = kinematics.transform_frame_to_world(q - dq, frame)
        jacobian[:3, j] = (plus[:3, 3] - minus[:3, 3]) / (2 * step)
        rotation_rate = (
            (plus[:3, :3] - minus[:3, :3])
            / (2 * step)
            @ kinematics.transform_frame_to_world(q, frame)[:3, :3].T
        )
        jacobian[3:, j] = [rotation_rate[2, 1], rotation_rate[0, 2], rotation_rate[1, 0]]
    return jacobian


@pytest.mark.parametrize("frame", ["dh_flange", "tool", "marker_1"])
def test_frame_jacobians_match_finite_differences(nominal_model, frame):
    rng = np.random.default_rng(5)
    model = perturbed_model(nominal_model, rng)
    kinematics = Kinematics(model)
    for q in model.random_configurations(5, rng):
        numerical = _numerical_twist(kinematics, q, frame)
        aligned = kinematics.frame_jacobian(q, frame, "local_world_aligned")
        np.testing.assert_allclose(aligned, numerical, atol=1e-8)
        rotation = kinematics.transform_frame_to_world(q, frame)[:3, :3]
        local = kinematics.frame_jacobian(q, frame, "local")
        np.testing.assert_allclose(local[:3], rotation.T @ numerical[:3], atol=1e-8)
        np.testing.assert_allclose(local[3:], rotation.T @ numerical[3:], atol=1e-8)


def test_bad_configurations_rejected(nominal_model):
    kinematics = Kinematics(nominal_model)
    with pytest.raises(ValueError, match="6 joint angles"):
        kinematics.transform_frame_to_world([0.0] * 5)
    with pytest.raises(ValueError, match="NaN"):
        kinematics.transform_frame_to_world([0.0, np.nan, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="shape"):
        forward_kinematics_dh(nominal_model, np.zeros((3, 5)))
    with pytest.raises(KeyError, match="unknown frame"):
        kinematics.transform_frame_to_world(np.zeros(6), "gripper")
    with pytest.raises(ValueError, match="reference"):
        kinematics.frame_jacobian(np.zeros(6), "dh_flange", "global")
