"""Issue 25, outputs: only regular files are written, never over an input of the same command, and a
``--force`` swap killed between its renames is repaired on the next run.

Device nodes are made with ``mknod`` in the test's own directory (a null device, c 1 3) and skip
where that is not allowed; nothing outside ``tmp_path`` is touched.
"""

from __future__ import annotations

import json
import os
import stat
import sys
from pathlib import Path

import pytest

from powerball_pin import atomic_output
from powerball_pin.atomic_output import OutputError, check_output_directory, output_directory
from powerball_pin.cli import main
from powerball_pin.model.model_file import default_model, save_model

CAMERA = {
    "transform_world_to_camera": [[1, 0, 0, 1], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
    "marker_offsets_in_flange": {"m1": [0.0, 0.0, 0.1]},
}


def one_error_line(capsys, command: str) -> str:
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"powerball {command}: error: "), err
    assert "Traceback" not in err
    return lines[0]


@pytest.fixture
def null_device(tmp_path) -> Path:
    path = tmp_path / "null"
    try:
        os.mknod(path, 0o666 | stat.S_IFCHR, os.makedev(1, 3))
    except (PermissionError, AttributeError, OSError):
        pytest.skip("mknod of a character device is not allowed here")
    return path


def test_a_character_device_at_the_output_is_refused_and_left_a_device(null_device, capsys):
    assert main(["urdf", "-o", str(null_device)]) == 2
    assert "character device" in one_error_line(capsys, "urdf")
    assert stat.S_ISCHR(os.lstat(null_device).st_mode)


def test_a_fifo_or_directory_at_the_output_is_refused(tmp_path, capsys):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    assert main(["export", "urdf", "-o", str(fifo)]) == 2
    assert "FIFO" in one_error_line(capsys, "export")
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert main(["urdf", "-o", str(tmp_path)]) == 2
    assert "directory" in one_error_line(capsys, "urdf")


@pytest.fixture
def inputs(tmp_path) -> dict[str, Path]:
    model = tmp_path / "m.yaml"
    save_model(default_model(), model)
    calibration = tmp_path / "cal"
    calibration.mkdir()
    report = calibration / "report.json"
    report.write_text(json.dumps(CAMERA))
    return {"model": model, "report": report, "calibration": calibration}


@pytest.mark.parametrize("case", ["eds", "camera", "markers", "ros-package", "hard link",
                                  "symlink", "record"])
def test_no_output_replaces_an_input_of_the_same_command(inputs, tmp_path, capsys, case):
    model, report = str(inputs["model"]), str(inputs["report"])
    link = tmp_path / "link.yaml"
    command = {
        "eds": ["export", "eds", "--model", model, "-o", model],
        "camera": ["export", "urdf", "--with-camera", report, "-o", report],
        "markers": ["export", "urdf", "--with-markers", report, "-o", report],
        "ros-package": ["export", "ros-package", "--with-camera", report, "-o",
                        str(inputs["calibration"]), "--force"],
        "hard link": ["urdf", "--model", model, "-o", str(link)],
        "symlink": ["export", "opw", "--model", str(link), "-o", model],
        "record": ["arm", "run-sequence", "--model", model, "--record", model,
                   "--interface", "virtual", "--channel", f"hostile-outputs-{os.getpid()}"],
    }[case]
    if case == "hard link":
        os.link(model, link)
    if case == "symlink":
        link.symlink_to(model)
    before = {path: path.read_bytes() for path in (inputs["model"], inputs["report"])}
    assert main(command) == 2
    assert "refusing to" in one_error_line(capsys, command[0])
    assert {path: path.read_bytes() for path in before} == before
    assert sorted(p.name for p in inputs["calibration"].iterdir()) == ["report.json"]


def test_every_file_opened_in_a_command_is_an_input_compared_by_device_and_inode(tmp_path):
    from powerball_pin.input_files import command_inputs, read_input

    source = tmp_path / "source.yaml"
    source.write_text("a: 1\n")
    alias = tmp_path / "alias.yaml"
    os.link(source, alias)
    with command_inputs():
        read_input(source)
        with pytest.raises(OutputError, match="refusing to overwrite the input"):
            atomic_output.write_text_atomic(alias, "b: 2\n")
        with pytest.raises(OutputError, match="holds the input"):
            check_output_directory(tmp_path, force=True)
    atomic_output.write_text_atomic(alias, "b: 2\n")  # outside the command: the caller decides
    assert alias.read_text() == "b: 2\n" and source.read_text() == "a: 1\n"  # a new inode


def test_a_force_swap_killed_between_its_renames_is_put_back_on_the_next_run(tmp_path):
    out = tmp_path / "out"
    # what SIGKILL between the two renames of the two-rename swap leaves: no `out`, the previous
    # run parked as .out.<random>.old
    parked = tmp_path / ".out.k1ll3d.old"
    parked.mkdir()
    (parked / "previous.txt").write_text("run 1")
    with pytest.raises(OutputError, match="not empty"):
        check_output_directory(out)  # the previous run is back, so it is refused without --force
    assert (out / "previous.txt").read_text() == "run 1" and not parked.exists()
    with output_directory(out, force=True) as staging:
        (staging / "new.txt").write_text("run 2")
    assert sorted(p.name for p in out.iterdir()) == ["new.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["out"]  # nothing parked or staged is left


def test_the_force_swap_is_one_atomic_exchange_where_the_system_has_it(tmp_path, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    (out / "old.txt").write_text("old")
    renames: list[tuple[str, str]] = []
    real_rename = os.rename
    monkeypatch.setattr(os, "rename", lambda a, b: (renames.append((a, b)), real_rename(a, b)))
    with output_directory(out, force=True) as staging:
        (staging / "new.txt").write_text("new")
    assert sorted(p.name for p in out.iterdir()) == ["new.txt"]
    if not sys.platform.startswith("linux"):
        pytest.skip("renameat2 exchange is Linux only: elsewhere the two-rename swap is used")
    assert renames == []  # no window in which `out` is missing
