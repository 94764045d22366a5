"""Rehearsal without hardware: ``powerball arm`` on the virtual bus; a recording synchronised and
calibrated.

The simulated tracker data come from the simulated arm's true joint positions
(recorded inside the simulation at every SYNC, not from the master's log),
through the forward kinematics to markers in a camera frame, with a known
clock offset: the synchronisation must find that offset in the recording, the
synchronised joint angles must reproduce the markers, and with markers from a
perturbed "physical" arm the calibration must fit them to the tracker noise.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time

import numpy as np
import pytest
from can_timing import RELAXED, relax_cli_timeouts

from powerball_pin import default_model
from powerball_pin.calibration.pipeline import calibrate
from powerball_pin.can.arm import Arm, ArmConfig
from powerball_pin.can.simulated_arm import SimulatedArm
from powerball_pin.cli import main
from powerball_pin.measurement.recording import (
    TrackerLog,
    read_joint_log,
    read_tracker_log,
    write_tracker_log,
)
from powerball_pin.measurement.synchronisation import build_samples, estimate_delay
from powerball_pin.model.dh_kinematics import positions_dh
from powerball_pin.model.model_file import save_model
from powerball_pin.model.perturbation import perturbed_model
from powerball_pin.model.transforms import transform_from_xyz_rpy
from powerball_pin.motion.sequences import DEFAULT_AMPLITUDES, calibration_sequence

_channels = itertools.count()


def fast_model(velocity_deg_s: float = 180.0):
    model = default_model()
    joints = tuple(
        dataclasses.replace(j, velocity=math.radians(velocity_deg_s)) for j in model.joints
    )
    return dataclasses.replace(model, joints=joints)


def marker_positions(model, q, offsets, world_to_camera):
    """Markers (K offsets in the flange) in the camera frame, (N, K, 3) metres."""
    world = np.stack([positions_dh(model, q, offset) for offset in offsets], axis=1)
    return world @ world_to_camera[:3, :3].T + world_to_camera[:3, 3]


@pytest.fixture
def channel(request):
    return f"pytest-{request.node.name}-{next(_channels)}-{time.monotonic_ns()}"


def test_cli_run_sequence_on_the_virtual_bus_records_a_readable_joint_log(
    channel, tmp_path, capsys, monkeypatch
):
    # the CLI's wiring is under test, not its timeouts: relax those it has no option for (SDO,
    # heartbeats), as a busy machine needs (can_timing.RELAXED)
    relax_cli_timeouts(monkeypatch)
    model_file = tmp_path / "fast.yaml"
    save_model(fast_model(), model_file, "nominal Powerball, 180 deg/s velocity limits (test)")
    record = tmp_path / "joints.csv"
    code = main(
        [
            "arm",
            "run-sequence",
            "--interface",
            "virtual",
            "--channel",
            channel,
            "--model",
            str(model_file),
            "--record",
            str(record),
            "--feedback-limit",
            "2.0",
            "--amplitude-scale",
            "0.1",
            "--dwell",
            "0.1",
            "--velocity-scale",
            "1",
        ]
    )
    out = capsys.readouterr().out
    assert code == 0, out
    assert "calibration sequence for schunk_powerball_lwa4p" in out and "recorded" in out
    log = read_joint_log(record)
    assert len(log) > 20 and log.dq is not None  # 10 ms SYNCs, however many a busy host sends
    # joint 1 went out by 0.1 x 90 deg (never beyond; short of it only by what a stall of the
    # control loop, the largest gap between rows, skipped at 180 deg/s) and back
    stall = max(0.0, float(np.diff(log.timestamps_ns).max()) * 1e-9 - 0.01)
    assert np.max(log.q[:, 0]) <= math.radians(9.2)
    assert np.max(log.q[:, 0]) >= math.radians(8.8) - math.radians(180.0) * stall
    assert f"{len(log)} samples" in out

    code = main(["arm", "status", "--interface", "virtual", "--channel", channel + "s",
                 "--feedback-limit", "2.0"])
    out = capsys.readouterr().out
    assert code == 0
    assert out.count("NMT operational") == 6 and "node 8 (joint_6)" in out
    assert out.count(" rad\n") == 6 and "deg" not in out  # radians, like every other printout
    code = main(["arm", "status", "--interface", "virtual", "--channel", channel + "s",
                 "--degrees"])
    assert code == 0 and capsys.readouterr().out.count(" deg\n") == 6


def test_cli_reports_a_missing_bus_as_one_line(tmp_path, capsys):
    code = main(["arm", "status", "--interface", "no-such-interface", "--channel", "x"])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("powerball arm: error:") and err.count("\n") == 1


def test_full_rehearsal_recording_synchronisation_and_calibration(channel, tmp_path):
    """Run the calibration sequence on the simulated arm, then synchronise and calibrate the
    recording."""
    model = fast_model(180.0)
    sequence = calibration_sequence(
        model, amplitudes=DEFAULT_AMPLITUDES * 0.6, dwell=0.1, velocity_scale=1.0
    )
    joints_path = tmp_path / "joints.csv"
    with (
        SimulatedArm(channel=channel, record_truth=True) as sim,
        Arm(
            model,
            ArmConfig(interface="virtual", channel=channel, **RELAXED),
        ) as arm,
    ):
        arm.enable()
        arm.run_trajectory(sequence, record=joints_path)
    joints = read_joint_log(joints_path)

    # a 50 Hz tracker on the simulation's true motion, its clock 0.37 s ahead of the host clock.
    # A tracker samples on its own clock, every 20 ms whatever the host does; the truth is known
    # exactly only at the SYNCs (which a busy host spaces irregularly: every second SYNC made a
    # tracker at a few Hz, whose delay could not be found at load 9), so a frame is the SYNC
    # nearest each 20 ms tick, none where the host sent no SYNC within 5 ms of the tick
    delay_s = 0.37
    sync_ns = np.array([stamp for stamp, _ in sim.truth], dtype=np.int64)
    sync_q = np.array([q for _, q in sim.truth])
    ticks = np.arange(joints.timestamps_ns[0], joints.timestamps_ns[-1], 20_000_000)
    nearest = np.clip(np.searchsorted(sync_ns, ticks), 1, len(sync_ns) - 1)
    nearest -= (ticks - sync_ns[nearest - 1]) < (sync_ns[nearest] - ticks)
    nearest = np.unique(nearest[np.abs(sync_ns[nearest] - ticks) <= 5_000_000])
    truth_ns, truth_q = sync_ns[nearest], sync_q[nearest]
    offsets = np.array([[0.05, 0.0, 0.03], [-0.04, 0.05, 0.02], [0.0, -0.06, 0.04]])
    world_to_camera = transform_from_xyz_rpy([0.2, -0.1, 2.0], [math.pi, 0.1, -0.3])
    stamps = truth_ns + round(delay_s * 1e9)
    # on this short sequence every move has nearly the same speed profile, so the speed
    # cross-correlation also peaks one move away (-3.03 s); estimate_delay's default +-5 s search
    # must still pick 0.37 s (it does so by the rigid-fit residual of each candidate peak)

    # 1. synchronisation: markers from the model the master ran (exact), the joint angles must
    # reproduce them
    tracker_path = tmp_path / "tracker.csv"
    write_tracker_log(
        tracker_path,
        TrackerLog(
            stamps, ["m1", "m2", "m3"], marker_positions(model, truth_q, offsets, world_to_camera)
        ),
    )
    tracker = read_tracker_log(tracker_path)
    estimate = estimate_delay(joints, tracker)
    assert estimate.delay_s == pytest.approx(delay_s, abs=0.02), estimate.summary()
    samples = build_samples(joints, tracker, estimate.delay_s)
    assert len(samples) > 0.5 * len(tracker)  # frames in gaps of the joint log are dropped
    predicted = marker_positions(model, samples.q, offsets, world_to_camera)
    error = np.linalg.norm(predicted - samples.positions, axis=2)
    print(
        f"delay {estimate.delay_s:.4f} s (true {delay_s}), marker residual max "
        f"{np.nanmax(error) * 1e3:.2f} mm, "
        f"median {np.nanmedian(error) * 1e3:.3f} mm, {len(samples)} of {len(tracker)} frames"
    )
    # the joint log's stamps are host receive times: on a loaded machine a late frame now and then
    # puts one sample of a fast move (180 deg/s) a few mm off (11.7 mm seen once at load ~6), so
    # the bound is on the 99th percentile; the median checks the synchronisation itself
    assert np.nanpercentile(error, 99) < 0.01 and np.nanmedian(error) < 0.002, (
        np.nanmax(error),
        np.nanpercentile(error, 99),
        np.nanmedian(error),
    )

    # 2. calibration: the physical arm differs from the nominal model (2 mm, 0.2 deg), tracker noise
    # 0.1 mm
    true_model = perturbed_model(model, np.random.default_rng(1), 0.002, math.radians(0.2))
    measured = marker_positions(true_model, truth_q, offsets, world_to_camera)
    measured += np.random.default_rng(2).normal(0.0, 1e-4, measured.shape)
    write_tracker_log(tracker_path, TrackerLog(stamps, ["m1", "m2", "m3"], measured))
    tracker = read_tracker_log(tracker_path)
    estimate = estimate_delay(joints, tracker)
    assert estimate.delay_s == pytest.approx(delay_s, abs=0.02), estimate.summary()
    result = calibrate(build_samples(joints, tracker, estimate.delay_s), model)
    print(
        f"calibration: RMS {result.errors_before.rms * 1e3:.3f} mm -> "
        f"{result.errors_after.rms * 1e3:.3f} mm, "
        f"held out {result.holdout_after.rms * 1e3:.3f} mm"
    )
    assert result.holdout_after.rms < 0.5 * result.errors_before.rms
    assert result.holdout_after.rms < 4e-4  # near the 0.17 mm (3-D) tracker noise
