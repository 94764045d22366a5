"""Rotation conversions used by the URDF writer and the model file."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from powerball_pin.model.transforms import (
    invert_transform,
    quaternion_from_rotation,
    rotation_angle_between,
    rotation_from_quaternion,
    rotation_from_rpy,
    rpy_from_rotation,
    transform_from_xyz_rpy,
)

angles = st.floats(-np.pi, np.pi, allow_nan=False)


@given(angles, st.floats(-np.pi / 2, np.pi / 2), angles)
def test_rpy_round_trip(roll, pitch, yaw):
    rotation = rotation_from_rpy([roll, pitch, yaw])
    np.testing.assert_allclose(rotation_from_rpy(rpy_from_rotation(rotation)), rotation, atol=1e-14)


def test_rpy_at_gimbal_lock():
    for pitch in (np.pi / 2, -np.pi / 2):
        rotation = rotation_from_rpy([0.3, pitch, -1.2])
        np.testing.assert_allclose(
            rotation_from_rpy(rpy_from_rotation(rotation)), rotation, atol=1e-15
        )


@given(angles, st.floats(-np.pi / 2, np.pi / 2), angles)
def test_quaternion_round_trip(roll, pitch, yaw):
    rotation = rotation_from_rpy([roll, pitch, yaw])
    quaternion = quaternion_from_rotation(rotation)
    assert quaternion[0] >= 0 and abs(np.linalg.norm(quaternion) - 1) < 1e-15
    np.testing.assert_allclose(rotation_from_quaternion(quaternion), rotation, atol=1e-15)


def test_invert_and_angle():
    transform = transform_from_xyz_rpy([0.1, -0.2, 0.3], [0.4, -0.5, 0.6])
    np.testing.assert_allclose(invert_transform(transform) @ transform, np.eye(4), atol=1e-15)
    assert abs(rotation_angle_between(np.eye(3), rotation_from_rpy([0, 0, 0.7])) - 0.7) < 1e-15
