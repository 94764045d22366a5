"""The printed text of ``powerball ik`` and ``fk``: each reason once, the deviation's unit, no
``-0.0000`` (tables), no ``-0.0`` (JSON), and the one formatting helper the view labels share."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from powerball_pin import default_model, save_model
from powerball_pin.cli import main
from powerball_pin.ik import classify, solve_ik
from powerball_pin.model.transforms import quaternion_from_rotation, transform_from_xyz_quaternion
from powerball_pin.number_format import fixed, plain_float

# a pose of the nominal Powerball whose solutions have q4 = -0.0 and 0.0 (the wrist is straight)
XYZ, QUAT_WXYZ = ("0.3", "0.1", "0.5"), ("0", "1", "0", "0")


def _ik(capsys, *argv: str) -> tuple[int, str]:
    status = main(["ik", *argv])
    return status, capsys.readouterr().out


def _negative_zeros(value) -> list[float]:
    if isinstance(value, float):
        return [value] if value == 0.0 and math.copysign(1.0, value) < 0 else []
    if isinstance(value, dict):
        value = list(value.values())
    if isinstance(value, list):
        return [zero for item in value for zero in _negative_zeros(item)]
    return []


def test_nothing_found_prints_the_reason_once(capsys):
    status, out = _ik(capsys, "--xyz", "3", "0", "0", "--quat", "1", "0", "0", "0")
    assert status == 1
    lines = out.splitlines()
    target = transform_from_xyz_quaternion([3, 0, 0], [1, 0, 0, 0])
    reason = solve_ik(default_model(), target).reason
    assert reason is not None and reason.startswith("unreachable: the wrist centre is 3.0")
    assert lines[2:] == [f"no solution: {reason}"]
    assert out.count("the wrist centre") == 1


def test_each_drop_reason_once_with_its_codes(capsys):
    status, out = _ik(capsys, "--xyz", *XYZ, "--quat", *QUAT_WXYZ)
    assert status == 0
    result = solve_ik(default_model(), transform_from_xyz_quaternion(
        [float(x) for x in XYZ], [float(x) for x in QUAT_WXYZ]))
    dropped_lines = [line for line in out.splitlines() if line.startswith("dropped ")]
    reasons = [line.split(": ", 1)[1] for line in dropped_lines]
    assert len(reasons) == len(set(reasons)) == len(set(result.dropped.values()))
    assert len(set(result.dropped.values())) < len(result.dropped)  # some codes share a reason
    for code, reason in result.dropped.items():
        [line] = [line for line in dropped_lines if re.search(rf"\b{code}\b", line.split(":")[0])]
        assert line.endswith(f": {reason}")


def test_no_negative_zero_in_table_or_json(capsys):
    result = solve_ik(default_model(), transform_from_xyz_quaternion(
        [float(x) for x in XYZ], [float(x) for x in QUAT_WXYZ]))
    # the premise: the solver's own numbers carry a negative zero
    assert _negative_zeros([list(s.q) for s in result.solutions])
    _, out = _ik(capsys, "--xyz", *XYZ, "--quat", *QUAT_WXYZ)
    assert "-0.0000" not in out and " 0.0000" in out
    _, out = _ik(capsys, "--xyz", *XYZ, "--quat", *QUAT_WXYZ, "--json")
    data = json.loads(out)
    assert _negative_zeros(data) == []
    assert 0.0 in [q for s in data["solutions"] for q in s["q"]]
    assert main(["fk", "0", "0", "0", "0", "0", "0", "--frame", "tool0"]) == 0
    out = capsys.readouterr().out
    assert "-0.000000000000" not in out and "0.000000000000" in out


@pytest.mark.parametrize(
    "joint, column, error, unit",
    [(1, 3, 2e-3, "rad"),  # alpha_2: axes 2 and 3 no longer parallel (an angle)
     (3, 2, 2e-3, "m")],  # a_4: wrist axes 4 and 5 no longer meet (a distance)
)
def test_refined_header_names_the_deviation_unit(joint, column, error, unit, capsys, tmp_path):
    model = default_model()
    table = model.dh_table()
    table[joint, column] += error
    calibrated = model.with_dh_table(table)
    classification = classify(calibrated)
    worst = max(classification.deviations, key=classification.deviations.__getitem__)
    path = tmp_path / "calibrated.yaml"
    save_model(calibrated, path)
    pose = np.array([[-1, 0, 0, 0.3], [0, 1, 0, 0.1], [0, 0, -1, 0.5], [0, 0, 0, 1.0]])
    assert np.allclose(quaternion_from_rotation(pose[:3, :3]), [0, 0, 1, 0])
    _, out = _ik(capsys, "--matrix", *map(str, pose.reshape(-1)), "--model", str(path))
    header = out.splitlines()[1]
    assert "refined path" in out.splitlines()[0]
    match = re.search(r"(\d\.\d\de-\d\d) (m|rad) off \((.+)\)$", header)
    assert match is not None, header
    assert match.group(2) == unit and match.group(3) == worst
    assert float(match.group(1)) == pytest.approx(classification.deviation, rel=1e-2)


def test_fixed_and_plain_float():
    assert fixed(-1e-9) == "0.0000" and fixed(-0.0) == "0.0000" and fixed(1e-9) == "0.0000"
    assert fixed(-0.25, 2, sign=True) == "-0.25" and fixed(0.25, 2, sign=True) == "+0.25"
    assert fixed(-1e-9, 2, sign=True) == "+0.00" and fixed(-0.0, 2, sign=True) == "+0.00"
    assert fixed(-3.14159, 3) == "-3.142" and fixed(-0.00051, 3) == "-0.001"
    assert math.copysign(1.0, plain_float(-0.0)) > 0 and plain_float(-2.5) == -2.5
    assert math.isnan(plain_float(float("nan")))
