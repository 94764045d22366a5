"""``powerball urdf`` and ``powerball fk`` through the real entry point."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import DATA_DIR

from powerball_pin import forward_kinematics_dh, urdf_from_model
from powerball_pin.cli import main


def test_urdf_to_stdout_and_file(capsys, tmp_path, nominal_model):
    assert main(["urdf"]) == 0
    assert capsys.readouterr().out == urdf_from_model(nominal_model)
    out = tmp_path / "robot.urdf"
    assert main(["urdf", "--model", str(DATA_DIR / "ur5_standard_dh.yaml"), "-o", str(out)]) == 0
    assert '<robot name="ur5">' in out.read_text()


def test_fk_json_matches_dh(capsys, nominal_model):
    q = [0.1, -0.2, 0.3, -0.4, 0.5, -0.6]
    assert main(["fk", *map(str, q), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(
        result["transform_frame_to_world"], forward_kinematics_dh(nominal_model, q), atol=1e-15
    )


def test_fk_table(capsys):
    assert main(["fk", "0", "0", "0", "0", "0", "0"]) == 0
    rows = [
        line.split() for line in capsys.readouterr().out.splitlines() if not line.startswith("#")
    ]
    assert float(rows[2][3]) == pytest.approx(0.935, abs=1e-12)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["fk", "0", "0", "0", "0", "0", "0", "--frame", "gripper"], "unknown frame 'gripper'"),
        (
            ["fk", "0", "0", "0", "0", "0", "0", "--model", "/no/such/file.yaml"],
            "/no/such/file.yaml: file: cannot be read",
        ),
    ],
)
def test_bad_arguments_one_line_error(capsys, argv, message):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_fk_wrong_count_and_degrees(capsys):
    assert main(["fk", "0", "0", "0", "0", "0"]) == 2
    assert "expected 6 joint angles q1..q6 in radians, got 5" in capsys.readouterr().err
    assert main(["fk", "0", "0", "0", "0", "0", "90"]) == 0
    assert "q6 = 90 rad is outside the joint limits" in capsys.readouterr().err


@pytest.mark.parametrize("argv", [["fk", "a", "0", "0", "0", "0", "0"], ["fk", *["nan"] * 6]])
def test_argparse_errors_exit_2(capsys, argv):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    assert "Traceback" not in capsys.readouterr().err


def test_fk_deflected_is_the_pose_under_gravity(capsys, nominal_model, tmp_path):
    from powerball_pin.model.gravity import deflected_configuration
    from powerball_pin.model.model_file import save_model

    model = nominal_model.with_compliances([0, 1 / 1.2e4, 1 / 6e3, 1 / 6e3, 1 / 2e3, 1 / 2e3])
    path = tmp_path / "compliant.yaml"
    save_model(model, path)
    q = [0.1, 1.2, -0.4, 0.3, 0.5, 0.2]
    assert main(["fk", *map(str, q), "--model", str(path), "--json", "--deflected"]) == 0
    data = json.loads(capsys.readouterr().out)
    expected = forward_kinematics_dh(model, deflected_configuration(model, np.array(q)))
    np.testing.assert_allclose(data["transform_frame_to_world"], expected, rtol=0, atol=1e-12)
    assert data["deflected"] is True
    assert np.abs(expected - forward_kinematics_dh(model, np.array(q))).max() > 1e-4
    assert main(["fk", *map(str, q), "--deflected"]) == 0
    assert "changes nothing" in capsys.readouterr().err
