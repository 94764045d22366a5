"""``powerball demo`` twice in a row: the second run recognises the first one's output and replaces
it; a directory it did not write (or one changed since) keeps the one output policy."""

from __future__ import annotations

import json

import pytest

from powerball_pin.cli import main
from powerball_pin.cli.demo_marker import MARKER_NAME


@pytest.fixture(scope="module")
def demo_twice(tmp_path_factory):
    """``powerball demo -o DIR && powerball demo -o DIR``: both exit codes, the second's output."""
    out = tmp_path_factory.mktemp("rerun") / "demo-output"
    first = main(["demo", "-o", str(out), "--quiet"])
    stale_text = (out / "calibration" / "report.json").read_text()
    second = main(["demo", "-o", str(out), "--quiet", "--seed", "1"])
    return out, first, second, stale_text


def test_demo_twice_in_a_row_exits_0_and_replaces_its_own_output(demo_twice, capsys):
    out, first, second, first_report = demo_twice
    assert (first, second) == (0, 0)
    marker = json.loads((out / MARKER_NAME).read_text())
    assert marker["written_by"] == "powerball demo"
    on_disk = {
        path.relative_to(out).as_posix() + ("/" if path.is_dir() else "")
        for path in out.rglob("*")
        if path.name != MARKER_NAME
    }
    assert set(marker["files"]) == on_disk
    assert (out / "calibration" / "report.json").read_text() != first_report  # seed 1 replaced it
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
