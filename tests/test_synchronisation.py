"""Delay estimation and sample building on simulated data with known delay, gaps and dropouts."""

from __future__ import annotations

import numpy as np
import pytest

from powerball_pin.measurement.recording import JointLog, TrackerLog
from powerball_pin.measurement.simulator import SimulationSettings, simulate_dataset
from powerball_pin.measurement.synchronisation import (
    build_samples,
    estimate_delay,
    interpolate_joints,
    rigid_outliers,
)

TRACKER_PERIOD = 1 / 120


@pytest.mark.parametrize(
    ("delay", "sequence", "seed"),
    [
        (0.0, "joint-by-joint", 1),
        (0.43, "joint-by-joint", 2),
        (1.2, "multi-joint", 3),
        (2.0, "joint-by-joint", 4),
        (3.0, "joint-by-joint", 5),
        (3.0, "multi-joint", 6),
        (-0.8, "joint-by-joint", 7),
    ],
)
def test_delay_is_recovered_within_one_tracker_period(
    delay: float, sequence: str, seed: int
) -> None:
    simulated = simulate_dataset(
        SimulationSettings(seed=seed, delay_s=delay, sequence=sequence, outlier_rate=0.002)
    )
    estimate = estimate_delay(simulated.joints, simulated.tracker)
    assert abs(estimate.delay_s - delay) < TRACKER_PERIOD, estimate.summary()
    assert (
        estimate.refined and estimate.residual_rms_m < 0.005
    )  # nominal model vs a true robot off by mm
    assert abs(estimate.coarse_delay_s - delay) < 0.2  # the correlation alone gets close
    assert estimate.onset_delay_s == pytest.approx(
        delay, abs=1.0
    )  # the onset is a rough cross-check


def test_delay_without_the_model_refinement_is_close() -> None:
    simulated = simulate_dataset(SimulationSettings(seed=9, delay_s=1.7))
    estimate = estimate_delay(simulated.joints, simulated.tracker, refine=False)
    assert not estimate.refined
    assert abs(estimate.delay_s - 1.7) < 3 * TRACKER_PERIOD


def test_kept_samples_match_what_gaps_and_dropouts_allow() -> None:
    settings = SimulationSettings(
        seed=11,
        delay_s=1.3,
        dropout_rate=0.04,
        outlier_rate=0.0,
        joint_gap_count=4,
        max_joint_gap_s=1.8,
    )
    simulated = simulate_dataset(settings)
    tracker = simulated.tracker
    samples = build_samples(simulated.joints, tracker, settings.delay_s, max_gap_s=0.05)
    summary = samples.summary
    # independent expectation from the truth: tracker times inside a joint gap, outside the joint
    # record
    stamps = tracker.timestamps_ns
    in_gap = np.zeros(stamps.size, dtype=bool)
    for start, stop in simulated.truth["joint_gaps_tracker_time_ns"]:
        if (stop - start) * 1e-9 > 0.05:
            in_gap |= (stamps > start) & (stamps < stop)
    delay_ns = round(settings.delay_s * 1e9)
    outside = (stamps < simulated.joints.timestamps_ns[0] + delay_ns) | (
        stamps > simulated.joints.timestamps_ns[-1] + delay_ns
    )
    none_visible = ~tracker.visible.any(axis=1)
    expected_keep = ~in_gap & ~outside & ~none_visible
    assert summary.dropped_joint_gap == int((in_gap & ~outside).sum()) > 100
    assert summary.dropped_outside_joint_log == int(outside.sum())
    assert summary.kept_frames == int(expected_keep.sum()) == len(samples)
    assert summary.dropped_no_marker == int((none_visible & ~in_gap & ~outside).sum())
    assert summary.marker_samples_kept == int(tracker.visible[expected_keep].sum())
    assert summary.marker_samples_lost == int((~tracker.visible[expected_keep]).sum()) > 0
    assert summary.marker_samples_outlier == 0  # no outliers simulated, none rejected
    assert summary.tracker_frames == (
        summary.kept_frames
        + summary.dropped_joint_gap
        + summary.dropped_outside_joint_log
        + summary.dropped_no_marker
    )
    np.testing.assert_array_equal(samples.timestamps_ns, stamps[expected_keep])
    # the interpolated joint angles are the true ones at those instants (encoder noise 1e-5 rad)
    true_q, _ = simulated.trajectory.sample(
        (samples.timestamps_ns - simulated.truth["trajectory_start_ns"]) * 1e-9
    )
    assert np.max(np.abs(samples.q - true_q)) < 1e-4
    assert "in joint gaps > 0.05 s" in str(summary)
    # far more than nearest-timestamp matching within 0.1 ms keeps (the thesis kept 172 of 11,000)
    nearest = np.abs(
        simulated.joints.timestamps_ns[
            np.clip(
                np.searchsorted(simulated.joints.timestamps_ns, stamps - delay_ns),
                0,
                len(simulated.joints) - 1,
            )
        ]
        - (stamps - delay_ns)
    )
    assert summary.kept_frames > 10 * int((nearest < 100_000).sum())


def test_outliers_are_rejected_by_the_rigid_distance_check() -> None:
    simulated = simulate_dataset(
        SimulationSettings(seed=12, outlier_rate=0.01, dropout_rate=0.0, joint_gap_count=0)
    )
    truth = np.zeros(simulated.tracker.visible.shape, dtype=bool)
    for n, k in simulated.truth["outlier_samples"]:
        truth[n, k] = True
    flagged = rigid_outliers(simulated.tracker.positions, 0.002)
    assert (flagged & truth).sum() >= 0.85 * truth.sum()
    assert (flagged & ~truth).sum() <= 0.01 * (~truth).sum()
    samples = build_samples(simulated.joints, simulated.tracker, simulated.settings.delay_s)
    assert samples.summary.marker_samples_outlier >= 0.85 * truth.sum()
    assert np.isnan(samples.positions).any()


def test_static_poses_match_exactly() -> None:
    simulated = simulate_dataset(SimulationSettings(sequence="static-poses", pose_count=20, seed=3))
    samples = build_samples(simulated.joints, simulated.tracker, 0.0)
    assert len(samples) == 21
    np.testing.assert_array_equal(samples.q, simulated.joints.q)
    np.testing.assert_array_equal(samples.joint_gap_s, 0.0)


def test_interpolation_is_exact_for_polynomials_it_represents() -> None:
    t = np.cumsum(np.random.default_rng(0).uniform(0.002, 0.02, 200))
    stamps = np.round(t * 1e9).astype(np.int64)
    t = stamps * 1e-9
    coefficients = np.random.default_rng(1).normal(size=(4, 6))
    cubic = sum(coefficients[i] * t[:, None] ** i for i in range(4))
    rate = sum(i * coefficients[i] * t[:, None] ** (i - 1) for i in range(1, 4))
    query = np.linspace(stamps[0], stamps[-1], 999).astype(np.int64)
    x = query[:, None] * 1e-9
    q, dq, _ = interpolate_joints(JointLog(stamps, cubic, rate), query, "hermite")
    np.testing.assert_allclose(q, sum(coefficients[i] * x**i for i in range(4)), atol=1e-9)
    np.testing.assert_allclose(
        dq, sum(i * coefficients[i] * x ** (i - 1) for i in range(1, 4)), atol=1e-7
    )
    linear = coefficients[0] + coefficients[1] * t[:, None]
    q, dq, _ = interpolate_joints(JointLog(stamps, linear), query)
    assert dq is None
    np.testing.assert_allclose(q, coefficients[0] + coefficients[1] * x, atol=1e-12)


def test_bad_synchronisation_inputs() -> None:
    joints = JointLog(np.arange(10) * 10_000_000, np.zeros((10, 6)))
    far = TrackerLog(np.arange(10) * 10_000_000 + 100 * 10**9, ["m"], np.zeros((10, 1, 3)))
    with pytest.raises(ValueError, match="do not overlap"):
        estimate_delay(joints, far)
    with pytest.raises(ValueError, match="at least 3"):
        estimate_delay(JointLog(np.arange(2), np.zeros((2, 6))), far)
    with pytest.raises(ValueError, match="max_gap_s must be positive"):
        build_samples(joints, far, 0.0, max_gap_s=0.0)
    with pytest.raises(ValueError, match="inside the joint log"):
        interpolate_joints(joints, np.array([-5]))
    with pytest.raises(ValueError, match="needs joint velocities"):
        interpolate_joints(joints, np.array([5]), "hermite")
