"""The simulator: truth within tolerances, measurements match an independent FK, files read back."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from powerball_pin.cli import main
from powerball_pin.measurement.dataset import DatasetError, load_dataset, read_truth
from powerball_pin.measurement.simulator import (
    UNIDENTIFIABLE_DH,
    SimulationSettings,
    simulate_dataset,
)
from powerball_pin.model.kinematics import Kinematics
from powerball_pin.model.model_file import default_model
from powerball_pin.model.transforms import invert_transform, is_rigid_transform

NOMINAL = default_model()
QUIET = dict(
    noise_m=0.0, dropout_rate=0.0, outlier_rate=0.0, encoder_noise_rad=0.0, tracker_jitter_s=0.0
)


def test_truth_is_realistic() -> None:
    simulated = simulate_dataset(SimulationSettings(seed=5))
    error = simulated.true_model.dh_table() - NOMINAL.dh_table()
    assert np.all(np.abs(error[:, [1, 2]]) <= 2e-3) and np.all(
        np.abs(error[:, [0, 3]]) <= math.radians(0.3)
    )
    assert np.count_nonzero(error) == 24  # every DH value is perturbed
    camera = simulated.transform_world_to_camera
    assert is_rigid_transform(camera)
    camera_position = invert_transform(camera)[:3, 3]
    assert np.hypot(*camera_position[:2]) == pytest.approx(2.5)
    # the arm is in front of the camera: every marker has positive depth
    assert np.all(simulated.tracker.positions[..., 2][simulated.tracker.visible] > 1.0)
    distances = np.linalg.norm(simulated.marker_offsets_in_flange, axis=1)
    assert np.all((distances >= 0.05) & (distances <= 0.15))
    untouched = simulate_dataset(
        SimulationSettings(seed=5, perturb_unidentifiable=False)
    ).true_model.dh_table()
    for joint, column in UNIDENTIFIABLE_DH:
        assert untouched[joint, column] == NOMINAL.dh_table()[joint, column]


def test_tracker_positions_match_pinocchio_forward_kinematics() -> None:
    simulated = simulate_dataset(SimulationSettings(seed=2, **QUIET))
    tracker = simulated.tracker
    times = (
        tracker.timestamps_ns - tracker.timestamps_ns[0]
    ) * 1e-9 - 2.0  # record starts 2 s before the run
    picks = np.linspace(0, len(tracker) - 1, 40).astype(int)
    q, _ = simulated.trajectory.sample(times[picks])
    kinematics = Kinematics(simulated.true_model)
    for row, configuration in zip(picks, q, strict=True):
        flange = simulated.transform_world_to_camera @ kinematics.transform_frame_to_world(
            configuration
        )
        expected = flange[:3, :3] @ simulated.marker_offsets_in_flange.T + flange[:3, 3:4]
        np.testing.assert_allclose(tracker.positions[row], expected.T, atol=1e-9)


def test_joint_log_is_delayed_gapped_and_jittered() -> None:
    settings = SimulationSettings(
        seed=4, delay_s=2.25, encoder_noise_rad=0.0, joint_gap_count=3, max_joint_gap_s=1.8
    )
    simulated = simulate_dataset(settings)
    joints = simulated.joints
    origin = simulated.truth["trajectory_start_ns"]
    # a joint sample stamped t happened at tracker time t + delay
    true_times = (joints.timestamps_ns - origin) * 1e-9 + 2.25
    q, dq = simulated.trajectory.sample(true_times)
    np.testing.assert_allclose(joints.q, q, atol=1e-9)
    np.testing.assert_allclose(joints.dq, dq, atol=1e-9)
    intervals = np.diff(joints.timestamps_ns) * 1e-9
    assert intervals.max() == pytest.approx(1.8, abs=0.01)  # the longest gap is max_joint_gap_s
    assert np.sum(intervals > 0.1) == len(simulated.truth["joint_gaps_tracker_time_ns"]) <= 3
    regular = intervals[intervals < 0.1]
    assert np.median(regular) == pytest.approx(1 / 250, rel=0.05)
    assert regular.std() > 0.1 / 250  # jitter


def test_noise_bias_dropouts_and_outliers_follow_the_settings() -> None:
    settings = SimulationSettings(
        seed=6, noise_m=2e-4, bias_m=(1e-3, -2e-3, 0.5e-3), dropout_rate=0.05, outlier_rate=0.01
    )
    noisy = simulate_dataset(settings)
    clean = simulate_dataset(SimulationSettings(seed=6, **QUIET))
    lost = ~noisy.tracker.visible
    assert lost.mean() == pytest.approx(0.05, abs=0.02)
    outliers = np.zeros_like(lost)
    for n, k in noisy.truth["outlier_samples"]:
        outliers[n, k] = True
    assert outliers.sum() / (~lost).sum() == pytest.approx(0.01, abs=0.004)
    residual = noisy.tracker.positions - clean.tracker.positions
    good = ~lost & ~outliers
    np.testing.assert_allclose(residual[good].mean(axis=0), settings.bias_m, atol=2e-5)
    np.testing.assert_allclose(residual[good].std(axis=0), 2e-4, rtol=0.05)
    assert np.all(np.linalg.norm(residual[outliers] - settings.bias_m, axis=1) > 0.004)


def test_static_poses_have_matching_timestamps() -> None:
    simulated = simulate_dataset(SimulationSettings(sequence="static-poses", pose_count=15, seed=1))
    np.testing.assert_array_equal(simulated.joints.timestamps_ns, simulated.tracker.timestamps_ns)
    assert len(simulated.tracker) == 16  # start pose + 15
    assert simulated.truth["delay_s"] == 0.0
    assert simulated.dataset.metadata["static_poses"] is True
    # every sample is taken at rest
    np.testing.assert_array_equal(simulated.joints.dq, 0.0)


def test_written_dataset_reads_back_through_the_readers(tmp_path: Path) -> None:
    simulated = simulate_dataset(SimulationSettings(seed=8, sequence="multi-joint", marker_count=2))
    simulated.write(tmp_path / "run")
    dataset = load_dataset(tmp_path / "run")
    np.testing.assert_array_equal(dataset.joints.timestamps_ns, simulated.joints.timestamps_ns)
    np.testing.assert_array_equal(dataset.joints.q, simulated.joints.q)
    np.testing.assert_array_equal(dataset.tracker.positions, simulated.tracker.positions)
    assert dataset.tracker.marker_names == ["marker_1", "marker_2"]
    assert dataset.metadata["sequence"] == "multi-joint"
    assert dataset.nominal_model().dh_table() == pytest.approx(NOMINAL.dh_table())
    metadata_text = (tmp_path / "run" / "dataset.json").read_text()
    assert (
        "delay" not in metadata_text and "dh_table" not in metadata_text
    )  # no truth in the metadata
    truth = read_truth(tmp_path / "run")
    assert truth.delay_s == simulated.settings.delay_s
    np.testing.assert_array_equal(truth.dh_table, simulated.true_model.dh_table())
    np.testing.assert_array_equal(
        truth.transform_world_to_camera, simulated.transform_world_to_camera
    )
    np.testing.assert_array_equal(
        truth.marker_offsets_in_flange, simulated.marker_offsets_in_flange
    )


def test_dataset_errors(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="not a directory"):
        load_dataset(tmp_path / "missing")
    with pytest.raises(DatasetError, match=r"dataset\.json: missing"):
        load_dataset(tmp_path)
    (tmp_path / "dataset.json").write_text("{not json")
    with pytest.raises(DatasetError, match="invalid JSON"):
        load_dataset(tmp_path)
    simulate_dataset(SimulationSettings(seed=1, sequence="static-poses", pose_count=3)).write(
        tmp_path / "ok"
    )
    metadata = json.loads((tmp_path / "ok" / "dataset.json").read_text())
    metadata["marker_names"] = ["a", "b", "c"]
    (tmp_path / "ok" / "dataset.json").write_text(json.dumps(metadata))
    with pytest.raises(DatasetError, match="do not match the tracker log"):
        load_dataset(tmp_path / "ok")


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        (dict(sequence="spiral"), "unknown sequence 'spiral'"),
        (dict(marker_count=0), "marker_count=0"),
        (dict(dropout_rate=1.5), "dropout_rate=1.5"),
        (dict(bias_m=(0.0, 1.0)), "bias_m"),
        (dict(delay_s=math.inf), "delay_s"),
    ],
)
def test_bad_settings(settings: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        SimulationSettings(**settings)


def test_cli_simulate_writes_a_readable_dataset(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "sim"
    assert main(["simulate", "-o", str(out), "--seed", "3", "--delay", "0.8", "--markers", "2",
                 "--noise-mm", "0.2", "--sequence", "joint-by-joint"]) == 0
    assert "tracker frames x 2 markers" in capsys.readouterr().out
    dataset = load_dataset(out)
    truth = read_truth(out)
    assert truth.delay_s == 0.8 and truth.raw["settings"]["noise_m"] == pytest.approx(2e-4)
    assert dataset.tracker.positions.shape[1] == 2
    assert main(["simulate", "-o", str(out), "--dropout", "2"]) == 2
    assert "dropout_rate=2.0" in capsys.readouterr().err


def test_compliant_arm_with_beta_and_payload_is_measured_under_load() -> None:
    """Markers follow Pinocchio's deflected FK of the true robot (beta in the URDF, gravity on its
    inertials)."""
    from powerball_pin.measurement.simulator import REALISTIC_POWERBALL_COMPLIANCE

    physics = dict(
        compliance_rad_per_nm=REALISTIC_POWERBALL_COMPLIANCE,
        beta_rad=(0, math.radians(0.1), 0, 0, 0, 0),
        payload_kg=1.5,
        payload_com_m=(0.0, 0.0, 0.06),
    )
    simulated = simulate_dataset(SimulationSettings(seed=2, **QUIET, **physics))
    rigid = simulate_dataset(SimulationSettings(seed=2, **QUIET))
    true_model = simulated.true_model
    np.testing.assert_array_equal(
        true_model.dh_table(), rigid.true_model.dh_table()
    )  # same geometry per seed
    np.testing.assert_array_equal(true_model.compliances(), REALISTIC_POWERBALL_COMPLIANCE)
    assert true_model.betas()[1] == math.radians(0.1) and true_model.payload.mass == 1.5
    assert simulated.nominal_model.payload == true_model.payload  # the user knows the payload
    tracker = simulated.tracker
    times = (tracker.timestamps_ns - tracker.timestamps_ns[0]) * 1e-9 - 2.0
    picks = np.linspace(0, len(tracker) - 1, 40).astype(int)
    q, _ = simulated.trajectory.sample(times[picks])
    kinematics = Kinematics(true_model)
    for row, configuration in zip(picks, q, strict=True):
        flange = simulated.transform_world_to_camera @ kinematics.transform_frame_to_world(
            configuration, deflected=True
        )
        expected = flange[:3, :3] @ simulated.marker_offsets_in_flange.T + flange[:3, 3:4]
        np.testing.assert_allclose(tracker.positions[row], expected.T, atol=1e-9)
    sag = np.nanmax(np.linalg.norm(tracker.positions - rigid.tracker.positions, axis=-1))
    assert 3e-4 < sag < 1e-2  # sub-millimetre to millimetres, as a harmonic-drive arm
    truth = simulated.truth
    assert truth["compliance_rad_per_nm"] == list(REALISTIC_POWERBALL_COMPLIANCE)
    assert truth["payload"] == {"mass_kg": 1.5, "com_m": [0.0, 0.0, 0.06]}


def test_simulate_cli_physics_flags(tmp_path: Path, capsys) -> None:
    assert (
        main(
            [
                "simulate",
                "-o",
                str(tmp_path / "d"),
                "--sequence",
                "static-poses",
                "--poses",
                "5",
                "--compliance",
                "realistic",
                "--beta",
                "0.05",
                "--payload",
                "2,0,0,50",
            ]
        )
        == 0
    )
    assert "joint stiffness 1.2e+04" in capsys.readouterr().out
    truth = json.loads((tmp_path / "d" / "truth.json").read_text())
    assert truth["beta_rad"][1] == pytest.approx(math.radians(0.05), abs=1e-18)
    assert truth["payload"]["com_m"] == [0.0, 0.0, 0.05]
    from powerball_pin.model.model_file import load_model

    assert load_model(tmp_path / "d" / "model_nominal.yaml").payload.mass == 2.0
    for flags, message in ((["--compliance", "12000"], "6 values in rad/Nm"),
                           (["--compliance", "0,1,0,0,0,0"], "below 0.1"),
                           (["--beta", "1,2"], "one angle (joint 2) or 6 angles"),
                           (["--payload", "heavy"], "expected none or numbers")):
        with pytest.raises(SystemExit) as error:
            main(["simulate", "-o", str(tmp_path / "e"), *flags])
        assert error.value.code == 2
        assert message in capsys.readouterr().err
