"""Static-pose laser-tracker workflow: joint angles in degrees and points in millimetres, from CSV
files.

A laser tracker measures a few reflector nests on the tool at each of a few
dozen static poses; one of them is the zero configuration (an ordinary pose).
The true arm sags under gravity (compliance on joints 2 and 3), as real arms do.
"""

import json
import math

import numpy as np

from powerball_pin.calibration.synthetic import (
    DEFAULT_CAMERA_POSE,
    SyntheticTruth,
    marker_positions,
)
from powerball_pin.cli import main
from powerball_pin.model.gravity import deflected_configuration
from powerball_pin.model.model_file import default_model, load_model
from powerball_pin.model.perturbation import perturbed_model

NESTS = np.array([[0.08, 0.0, 0.05], [-0.04, 0.07, 0.08], [-0.04, -0.07, 0.11]])  # m, flange frame
NOISE = 3e-5  # m per axis: a laser tracker at 2 m


def test_static_poses_from_degree_and_millimetre_csv_files(tmp_path, capsys):
    rng = np.random.default_rng(21)
    nominal = default_model()
    true = perturbed_model(nominal, rng, 0.001, math.radians(0.1), distribution="gaussian")
    true = true.with_compliances([0.0, 1.0e-4, 1.5e-4, 0.0, 0.0, 0.0])
    q = nominal.random_configurations(60, rng)
    q[17] = 0.0  # the zero configuration, as any other pose
    truth = SyntheticTruth(true, DEFAULT_CAMERA_POSE, NESTS, NOISE)
    points = marker_positions(
        truth, deflected_configuration(true, q), rng
    )  # (N, 3, 3) m, tracker frame
    stamps = np.arange(len(q)) * 5_000_000_000  # one pose every 5 s
    joints = tmp_path / "joints.csv"
    tracker = tmp_path / "tracker.csv"
    joints.write_text(
        "timestamp_ns,q1,q2,q3,q4,q5,q6\n"
        + "".join(
            f"{t}," + ",".join(f"{v:.6f}" for v in np.degrees(row)) + "\n"
            for t, row in zip(stamps, q, strict=True)
        )
    )
    header = ",".join(f"nest{k + 1}_{axis}" for k in range(3) for axis in "xyz")
    tracker.write_text(f"timestamp_ns,{header}\n" + "".join(
        f"{t}," + ",".join(f"{v:.5f}" for v in row.reshape(-1) * 1e3) + "\n"
        for t, row in zip(stamps, points, strict=True)))
    out = tmp_path / "out"
    assert (
        main(
            [
                "calibrate",
                "--joints",
                str(joints),
                "--tracker",
                str(tracker),
                "--angle-unit",
                "deg",
                "--length-unit",
                "mm",
                "--delay",
                "0",
                "-o",
                str(out),
                "--no-plots",
                "--quiet",
            ]
        )
        == 0
    )
    printed = capsys.readouterr().out
    assert "the same for both): geometric model RMS" in printed
    assert "terms estimated beyond the geometry: compliance_" in printed
    report = json.loads((out / "report.json").read_text())
    assert report["samples"]["used"] == 60 and report["start"] == "kabsch"
    assert "compliance" in report["model_selection"]["chosen_terms"]
    held = report["held_out"]
    floor = NOISE * math.sqrt(3)
    assert held["after"]["rms_m"] < 1.3 * floor < held["geometric"]["rms_m"]
    joint_2 = report["deflection"]["joints"][1]
    assert abs(joint_2["compliance_rad_per_Nm"] - 1.0e-4) < 3 * joint_2["compliance_std_rad_per_Nm"]
    assert joint_2["stiffness_Nm_per_rad"] > 0
    calibrated = load_model(out / "model_calibrated.yaml")
    assert [frame.name for frame in calibrated.frames][-3:] == ["nest1", "nest2", "nest3"]
    assert calibrated.compliances()[1] == joint_2["compliance_rad_per_Nm"]
