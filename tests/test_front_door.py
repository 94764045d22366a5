"""The front door: ``powerball demo`` twice in a row (the second run recognises the first one's
output and replaces it; a directory it did not write, or one changed since, keeps the one output
policy), and the figures the docs quote from commands on the demo's output are what those commands
print."""

from __future__ import annotations

import json
import math
import re

import pytest
from conftest import REPO_ROOT

from powerball_pin.cli import main
from powerball_pin.cli.demo_marker import MARKER_NAME


@pytest.fixture(scope="module")
def demo_twice(tmp_path_factory):
    """``powerball demo -o DIR && powerball demo -o DIR`` (seed 0, as the README runs it): both
    exit codes, the output directory and the first run's directory inode."""
    out = tmp_path_factory.mktemp("rerun") / "demo-output"
    first = main(["demo", "-o", str(out), "--quiet"])
    first_inode = out.stat().st_ino
    second = main(["demo", "-o", str(out), "--quiet"])
    return out, first, second, first_inode


def test_demo_twice_in_a_row_exits_0_and_replaces_its_own_output(demo_twice, capsys):
    out, first, second, first_inode = demo_twice
    assert (first, second) == (0, 0)
    assert out.stat().st_ino != first_inode  # a new directory swapped in whole
    marker = json.loads((out / MARKER_NAME).read_text())
    assert marker["written_by"] == "powerball demo"
    on_disk = {
        path.relative_to(out).as_posix() + ("/" if path.is_dir() else "")
        for path in out.rglob("*")
        if path.name != MARKER_NAME
    }
    assert set(marker["files"]) == on_disk
    assert not list(out.parent.glob(".demo-output.*"))  # no staging or retired directory left


def _refused(out, capsys, *expected):
    code = main(["demo", "-o", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    for text in expected:
        assert text in err, err
    return err


def test_a_changed_demo_output_or_a_foreign_directory_needs_force(demo_twice, tmp_path, capsys):
    import shutil

    out = tmp_path / "copy"
    shutil.copytree(demo_twice[0], out, symlinks=True)
    (out / "notes.txt").write_text("mine")
    _refused(out, capsys, "not an unchanged output of powerball demo", "notes.txt was added",
             "--force")
    (out / "notes.txt").unlink()
    (out / "calibration" / "report.json").write_text("{}")
    _refused(out, capsys, "calibration/report.json was changed")
    (out / MARKER_NAME).write_text(json.dumps({"written_by": "me", "format": 1, "files": {}}))
    _refused(out, capsys, "was not written by powerball demo")
    (out / MARKER_NAME).write_text("not json")
    _refused(out, capsys, "is not the demo's JSON")
    (out / MARKER_NAME).unlink()
    _refused(out, capsys, "output directory is not empty", "--force")
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "data.csv").write_text("1,2\n")
    _refused(foreign, capsys, "output directory is not empty")
    assert (foreign / "data.csv").read_text() == "1,2\n"


def _number(pattern: str, text: str, where: str) -> float:
    found = re.search(pattern, text)
    assert found, f"{where}: no match for {pattern!r}"
    return float(found.group(1))


def test_the_figures_the_docs_quote_are_what_the_commands_print(demo_twice, tmp_path, capsys):
    """docs/visualization.md (the default magnification and RMS errors of ``view calibration`` on
    the demo) and docs/export.md (the OPW error of ``export opw --approximate`` on the demo's
    calibrated model, its c1 and c4, the held-out error in report.json): deterministic (seed 0),
    so compared to the printed precision."""
    out = demo_twice[0]
    capsys.readouterr()
    assert main(["view", "calibration", str(out / "calibration"), "--html",
                 str(tmp_path / "view.html"), "--quiet"]) == 0
    printed = capsys.readouterr().out
    visualization = (REPO_ROOT / "docs" / "visualization.md").read_text()
    doc = re.search(r"\(x(\d+) on the demo[^)]*\)", visualization)
    assert doc, "docs/visualization.md: no '(xN on the demo ...)'"
    assert float(doc.group(1)) == _number(r"error vectors x(\d+(?:\.\d+)?)", printed, "view")
    for which in ("nominal", "calibrated"):
        quoted = _number(rf"RMS ([\d.]+) mm {which}", doc.group(0), "docs/visualization.md")
        shown = _number(rf"([\d.]+) mm {which}", printed, "view calibration")
        assert quoted == pytest.approx(shown, abs=0.0051), which

    opw = tmp_path / "opw.yaml"
    assert main(["export", "opw", "--model", str(out / "calibration" / "model_calibrated.yaml"),
                 "--approximate", "-o", str(opw)]) == 0
    capsys.readouterr()
    opw_text = opw.read_text()
    export = (REPO_ROOT / "docs" / "export.md").read_text()
    quoted = re.search(r"the file says ([\d.]+) mm / ([\d.]+)° for the keys alone, with c1 = "
                       r"([\d.]+) m and\s+c4 = ([\d.]+) m", export)
    assert quoted, "docs/export.md: the OPW sentence changed"
    keys_only = opw_text.split("flange_error_keys_only", 1)[1]
    position_mm = _number(r"max_position_m: ([-\d.e]+)", keys_only, "opw.yaml") * 1e3
    angle_deg = math.degrees(_number(r"max_angle_rad: ([-\d.e]+)", keys_only, "opw.yaml"))
    assert float(quoted.group(1)) == pytest.approx(position_mm, abs=0.0051)
    assert float(quoted.group(2)) == pytest.approx(angle_deg, abs=0.0051)
    assert float(quoted.group(3)) == pytest.approx(
        _number(r"\bc1: ([-\d.e]+)", opw_text, "opw.yaml"), abs=5.1e-5)
    assert float(quoted.group(4)) == pytest.approx(
        _number(r"\bc4: ([-\d.e]+)", opw_text, "opw.yaml"), abs=5.1e-5)
    report = json.loads((out / "calibration" / "report.json").read_text())
    held_out = re.search(r"held-out error is ([\d.]+) mm RMS \(([\d.]+) mm max\)", export)
    assert held_out, "docs/export.md: the held-out sentence changed"
    assert float(held_out.group(1)) == pytest.approx(
        report["held_out"]["after"]["rms_m"] * 1e3, abs=0.00051)
