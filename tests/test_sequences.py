"""Calibration sequences stay inside limits, move one joint at a time; observability compares them.
"""

from __future__ import annotations

import numpy as np
import pytest

from powerball_pin.model.dh_kinematics import positions_dh
from powerball_pin.model.model_file import default_model
from powerball_pin.model.transforms import transform_from_xyz_rpy
from powerball_pin.motion.observability import (
    DEFAULT_MARKER_OFFSETS,
    identifiable_count,
    nuisance_regressor,
    observability_index,
    position_regressor,
)
from powerball_pin.motion.sequences import (
    calibration_sequence,
    multi_joint_sequence,
    static_pose_sequence,
    trajectory_observability,
)

MODEL = default_model()


def _dense(trajectory, step: float = 0.01):
    times = np.arange(0.0, trajectory.duration + step, step)
    q, dq = trajectory.sample(times)
    return times, q, dq


def test_joint_by_joint_sequence_moves_one_joint_at_a_time_inside_limits() -> None:
    trajectory = calibration_sequence(MODEL, dwell=0.5, velocity_scale=0.8)
    times, q, dq = _dense(trajectory)
    assert np.all(MODEL.within_limits(q))
    lower, upper = MODEL.joint_limits()
    margin = np.radians(5.0)
    assert np.all(q >= lower + margin - 1e-12) and np.all(q <= upper - margin + 1e-12)
    assert np.all(np.abs(dq) <= 0.8 * MODEL.velocity_limits() * (1 + 1e-9))
    moving = trajectory.moving_joint(times)
    for joint in range(6):
        inside = moving == joint
        assert inside.any(), f"joint {joint + 1} never moves"
        others = np.delete(np.arange(6), joint)
        np.testing.assert_array_equal(dq[inside][:, others], 0.0)
        assert np.max(np.abs(dq[inside, joint])) > 0.0
    np.testing.assert_array_equal(dq[moving == -1], 0.0)  # dwells are at rest
    moves = trajectory.moves
    assert [segment.joint for segment in moves] == [0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5]
    np.testing.assert_allclose(q[-1], np.zeros(6), atol=1e-12)  # back at the start
    # the velocity integrates to the position (finite differences of q against dq)
    np.testing.assert_allclose(np.gradient(q, times, axis=0)[1:-1], dq[1:-1], atol=3e-3)


def test_amplitudes_are_clipped_to_the_limits_with_a_margin() -> None:
    lower, upper = MODEL.joint_limits()
    start = np.array([upper[0] - 0.2, 0.0, lower[2] + 0.2, 0.0, 0.0, 0.0])
    trajectory = calibration_sequence(
        MODEL, start=start, amplitudes=[1.0, 5.0, 1.0, -5.0, 0.0, 0.3], margin=0.1
    )
    _, q, _ = _dense(trajectory)
    assert np.all(q >= lower + 0.1 - 1e-12) and np.all(q <= upper - 0.1 + 1e-12)
    targets = {segment.joint: segment.q_end for segment in trajectory.moves[::2]}
    assert set(targets) == {0, 1, 2, 3, 5}  # joint 5 had a zero amplitude
    assert targets[0][0] == pytest.approx(start[0] - 1.0)  # +1 rad had no room: went the other way
    assert targets[1][1] == pytest.approx(upper[1] - 0.1)  # clipped
    assert targets[2][2] == pytest.approx(start[2] + 1.0)  # -1 rad had no room: other way
    assert targets[3][3] == pytest.approx(lower[3] + 0.1)
    assert targets[5][5] == pytest.approx(0.3)


def test_bad_sequence_arguments() -> None:
    with pytest.raises(ValueError, match=r"joint 2 at 3\.0000 rad is outside its limits"):
        calibration_sequence(MODEL, start=[0, 3.0, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="amplitudes must have 6"):
        calibration_sequence(MODEL, amplitudes=[1, 2])
    with pytest.raises(ValueError, match="velocity_scale"):
        calibration_sequence(MODEL, velocity_scale=2.0)
    with pytest.raises(ValueError, match="pose 1 is outside"):
        multi_joint_sequence(MODEL, poses=[[0] * 6, [0, 0, 0, 0, 3.0, 0]])


def test_multi_joint_sequence_goes_through_the_poses_inside_limits() -> None:
    poses = MODEL.random_configurations(5, np.random.default_rng(4)) * 0.5
    trajectory = multi_joint_sequence(MODEL, poses=poses, dwell=0.3)
    ends = np.array([segment.q_end for segment in trajectory.moves])
    np.testing.assert_allclose(ends[:-1], poses)
    assert all(segment.joint is None for segment in trajectory.moves)
    _, q, dq = _dense(multi_joint_sequence(MODEL, count=10, rng=np.random.default_rng(1)))
    assert np.all(MODEL.within_limits(q))
    assert np.all(np.abs(dq) <= 0.5 * MODEL.velocity_limits() * (1 + 1e-9))
    static = static_pose_sequence(MODEL, count=7)
    assert sum(segment.kind == "dwell" for segment in static.segments) == 8


def test_regressor_predicts_the_effect_of_a_small_dh_change() -> None:
    rng = np.random.default_rng(7)
    q = MODEL.random_configurations(20, rng)
    regressor = position_regressor(MODEL, q, DEFAULT_MARKER_OFFSETS)
    nominal = np.stack([positions_dh(MODEL, q, m) for m in DEFAULT_MARKER_OFFSETS], 1)  # (N, K, 3)
    direction = rng.normal(0, 1, 24)
    for size, tolerance in (
        (1e-5, 1e-3),
        (1e-6, 1e-4),
    ):  # the linearisation error shrinks with the step
        delta = size * direction
        changed = MODEL.with_dh_table(MODEL.dh_table() + delta.reshape(6, 4))
        actual = (
            np.stack([positions_dh(changed, q, m) for m in DEFAULT_MARKER_OFFSETS], 1) - nominal
        ).reshape(-1)
        assert np.linalg.norm(regressor @ delta - actual) < tolerance * np.linalg.norm(actual)
    # a change of camera pose lies exactly in the nuisance span
    camera = transform_from_xyz_rpy([1e-5, -2e-5, 3e-5], [2e-6, 1e-6, -3e-6])
    moved = np.einsum("ij,nkj->nki", camera[:3, :3], nominal) + camera[:3, 3]
    change = (moved - nominal).reshape(-1)
    basis, _ = np.linalg.qr(nuisance_regressor(MODEL, q, DEFAULT_MARKER_OFFSETS))
    assert np.linalg.norm(change - basis @ (basis.T @ change)) < 1e-6 * np.linalg.norm(change)


def test_identifiable_parameters_of_the_powerball() -> None:
    assert identifiable_count(MODEL) == 17
    report = observability_index(MODEL, MODEL.random_configurations(100, np.random.default_rng(0)))
    assert report.rank == 17
    assert report.singular_values[17] < 1e-8 * report.singular_values[0]
    assert sorted(report.unobservable_directions) == sorted(
        ["1 theta_offset1", "1 d1", "1 theta_offset6", "1 d6", "1 a6", "1 alpha6", "1 d2 +1 d3"])


def test_multi_joint_sequence_is_better_conditioned_than_joint_by_joint() -> None:
    joint_by_joint = trajectory_observability(MODEL, calibration_sequence(MODEL))
    multi_joint = trajectory_observability(
        MODEL, multi_joint_sequence(MODEL, rng=np.random.default_rng(0))
    )
    print("joint-by-joint:", joint_by_joint.summary())
    print("multi-joint:   ", multi_joint.summary())
    assert joint_by_joint.rank == multi_joint.rank == 17
    assert multi_joint.borm_menq_index > 1.5 * joint_by_joint.borm_menq_index
    assert multi_joint.smallest_singular_value > 1.5 * joint_by_joint.smallest_singular_value
    # a sequence that never moves joint 3 cannot see a3, d4 ... : s_min collapses
    frozen = trajectory_observability(
        MODEL, calibration_sequence(MODEL, amplitudes=[1.5, 1.0, 0, 1.5, 1.0, 1.5])
    )
    assert frozen.smallest_singular_value < 1e-3 * joint_by_joint.smallest_singular_value
