"""``powerball ik``: table and JSON output, pose input forms, one-line errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from powerball_pin import default_model, forward_kinematics_dh
from powerball_pin.cli import main
from powerball_pin.ik import TOPOLOGIES
from powerball_pin.model.transforms import quaternion_from_rotation

TABLE_4_2 = [-1.950, -0.717, -2.081, 2.575, 1.634, 0.938]


@pytest.fixture(scope="module")
def target():
    return forward_kinematics_dh(default_model(), np.array(TABLE_4_2))


def matrix_args(target):
    return ["--matrix", *[repr(float(x)) for x in target.reshape(-1)]]


def test_table_output_like_table_4_3(target, capsys):
    assert main(["ik", *matrix_args(target)]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert "analytic path" in lines[0]
    topology_row = next(line for line in lines if line.startswith("topology"))
    assert topology_row.split()[1:] == list(TOPOLOGIES)
    theta1 = next(line for line in lines if line.startswith("theta1")).split()[1:]
    assert [round(float(x), 2) for x in theta1] == [1.19, -1.95] * 4


def test_json_output_and_previous(target, capsys):
    assert main(["ik", *matrix_args(target), "--previous", *map(str, TABLE_4_2), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["method"] == "analytic" and len(data["solutions"]) == 8
    assert data["nearest"]["topology"] == "100"
    assert np.allclose(data["nearest"]["q"], TABLE_4_2, atol=1e-9)
    assert data["dropped"] == {} and data["reason"] is None
    model = default_model()
    for solution in data["solutions"]:
        assert np.abs(forward_kinematics_dh(model, np.array(solution["q"])) - target).max() < 1e-9


def test_xyz_quaternion_input(target, capsys):
    quaternion = quaternion_from_rotation(target[:3, :3])
    argv = [
        "ik",
        "--xyz",
        *map(repr, target[:3, 3].tolist()),
        "--quat",
        *map(repr, quaternion.tolist()),
        "--json",
    ]
    assert main(argv) == 0
    data = json.loads(capsys.readouterr().out)
    assert {s["topology"] for s in data["solutions"]} == set(TOPOLOGIES)


def test_rounded_thesis_matrix_needs_orthonormalize(capsys):
    # the 0T6 printed in the thesis (3 decimals, translation converted from mm to m)
    rounded = ["-0.834", "-0.118", "-0.538", "-0.065739", "-0.200", "0.975", "0.095", "-0.056379",
               "0.514", "0.187", "-0.837", "0.468762", "0", "0", "0", "1"]
    assert main(["ik", "--matrix", *rounded]) == 2
    assert "not a rotation" in capsys.readouterr().err
    assert main(["ik", "--matrix", *rounded, "--orthonormalize", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    nearest_100 = next(s for s in data["solutions"] if s["topology"] == "100")
    assert np.abs(np.array(nearest_100["q"]) - TABLE_4_2).max() < 1e-2


def test_unreachable_exit_status_and_reason(capsys):
    assert main(["ik", "--xyz", "2", "0", "0", "--quat", "1", "0", "0", "0", "--json"]) == 1
    data = json.loads(capsys.readouterr().out)
    assert data["solutions"] == [] and data["reason"].startswith("unreachable")


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--xyz", "0.3", "0", "0.5"], "--xyz needs --quat"),
        (["--xyz", "0.3", "0", "0.5", "--quat", "1", "0", "0", "1"], "unit quaternion"),
        (["--matrix", *"1 0 0 0 0 1 0 0 0 0 2 0 0 0 0 1".split()], "not a rotation"),
        (
            ["--matrix", *"1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1".split(), "--frame", "camera"],
            "unknown frame",
        ),
    ],
)
def test_bad_input_one_line_error(argv, message, capsys):
    assert main(["ik", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


def test_nan_and_wrong_count_rejected_by_argparse(capsys):
    with pytest.raises(SystemExit) as error:
        main(["ik", "--matrix", "1", "0", "0", "nan", *["0"] * 12])
    assert error.value.code == 2
    with pytest.raises(SystemExit):
        main(["ik", "--matrix", "1", "0", "0"])
    assert "expected" in capsys.readouterr().err
