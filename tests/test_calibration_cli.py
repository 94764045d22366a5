"""``powerball calibrate`` on datasets written by the simulator (truth read only to score the
result)."""

import json
import math

import numpy as np
import pinocchio as pin
import pytest

from powerball_pin.cli import main
from powerball_pin.measurement.dataset import read_truth
from powerball_pin.measurement.simulator import SimulationSettings, simulate_dataset
from powerball_pin.model.model_file import load_model


def test_static_pose_dataset_calibrates_with_plots(tmp_path, capsys):
    data, out = tmp_path / "static", tmp_path / "out"
    simulate_dataset(SimulationSettings(seed=4, sequence="static-poses", pose_count=60)).write(data)
    assert main(["calibrate", str(data), "-o", str(out)]) == 0
    captured = capsys.readouterr()
    printed = captured.out
    assert "RMS error" in printed and "fixed at nominal" in printed
    # stderr is not a terminal here: no progress at all; every iteration is in the log instead
    assert captured.err == "" and printed.count("\n") <= 12  # issue 30: a dozen lines
    log = (out / "calibrate.log").read_text()
    assert log.count("final fit: iteration") >= 2 and "summary:\nsamples:" in log
    assert "marker_marker" not in (out / "report.json").read_text() + log
    # the view's legend reads the same parameter changes and deviations from report.json
    from powerball_pin.visualization.calibration_files import load_calibration_view_data

    changes = {p.name: p for p in load_calibration_view_data(out).parameters}
    report_parameters = json.loads((out / "report.json").read_text())["parameters"]
    assert set(changes) == {p["name"] for p in report_parameters} and "marker_1_x" in changes
    for p in report_parameters:
        assert changes[p["name"]].change == pytest.approx(p["value"] - p["start"], abs=1e-15)
        if p["free"]:
            assert changes[p["name"]].std == pytest.approx(p["std"])
    report = json.loads((out / "report.json").read_text())
    assert report["delay_s"] == 0.0 and report["start"] == "kabsch"
    assert (
        not report["delay_refinement"]["estimated"]
        and "static poses" in report["delay_refinement"]["fixed_reason"]
    )
    assert "residual delay: not estimated" in printed
    assert report["held_out"]["after"]["rms_m"] < report["held_out"]["before"]["rms_m"]
    assert "d_3" in report["fixed_parameters"]
    free = [p for p in report["parameters"] if p["free"]]
    assert all(p["std"] > 0 for p in free)
    for name in ("cpa_axes.png", "parameter_convergence.png", "per_axis.png", "track_errors.png",
                 "error_per_iteration.png"):
        if name != "cpa_axes.png":  # static poses: no Circle Point Analysis
            assert (out / name).read_bytes()[:4] == b"\x89PNG"
    assert pin.buildModelFromUrdf(str(out / "robot_calibrated.urdf")).nq == 6
    calibrated = load_model(out / "model_calibrated.yaml")
    np.testing.assert_allclose(
        calibrated.dh_table(), report["model"]["dh_table_calibrated"], atol=1e-12
    )


def test_joint_by_joint_dataset_recovers_truth(tmp_path):
    data, out = tmp_path / "run", tmp_path / "out"
    settings = SimulationSettings(seed=6, perturb_unidentifiable=False)
    simulate_dataset(settings).write(data)
    assert main(["calibrate", str(data), "-o", str(out), "--quiet", "--no-plots"]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["start"] == "circle_point_analysis"
    floor = settings.noise_m * math.sqrt(3)
    assert report["held_out"]["after"]["rms_m"] < 1.5 * floor  # the estimated delay adds a little
    refinement = report["delay_refinement"]
    assert refinement["estimated"] and refinement["velocity_source"] == "joint log"
    assert refinement["refined_delay_s"] == pytest.approx(
        report["delay_s"] + refinement["residual_s"]
    )
    assert abs(refinement["refined_delay_s"] - settings.delay_s) < max(
        3 * refinement["std_s"], 1e-5
    )
    assert next(p for p in report["parameters"] if p["name"] == "delay_residual")["unit"] == "s"
    truth = read_truth(data)
    dh = np.array(report["model"]["dh_table_calibrated"])
    error = dh - truth.dh_table
    # axes 2 and 3 are parallel (alpha_2 = pi): only d_2 - d_3 is determined (d_3 is fixed at
    # nominal)
    assert abs(error[1, 1] - error[2, 1]) < 5e-4
    error[1:3, 1] = 0.0
    assert np.abs(error[:5, 1:3]).max() < 5e-4  # metres
    assert np.abs(error[1:5, [0, 3]]).max() < math.radians(0.05)


def test_cli_input_errors(tmp_path, capsys):
    assert main(["calibrate", "-o", str(tmp_path)]) == 2
    assert "give a DATASET_DIR" in capsys.readouterr().err
    assert main(["calibrate", str(tmp_path / "missing"), "-o", str(tmp_path)]) == 2
    assert "not a directory" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["calibrate", str(tmp_path), "-o", str(tmp_path), "--loss", "l2"])


def test_demo_simulates_and_calibrates(tmp_path, capsys):
    assert main(["demo", "-o", str(tmp_path), "--seed", "1"]) == 0
    printed = capsys.readouterr().out
    assert "start from circle point analysis" in printed
    report = json.loads((tmp_path / "calibration" / "report.json").read_text())
    assert report["held_out"]["after"]["rms_m"] < 0.5 * report["held_out"]["before"]["rms_m"]
    assert (tmp_path / "dataset" / "truth.json").exists()
    assert (tmp_path / "calibration" / "cpa_axes.png").exists()
