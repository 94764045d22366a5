"""Issue 25, inputs: every reader reads through the one bounded opener (regular files only, a byte
budget counted while reading, one line for a decoding error), dataset.json paths stay inside the
dataset, and the camera, marker and report loaders use the hardened YAML / JSON loader.

FIFOs are made in ``tmp_path``; a reader that blocked on one would hang, so each such case runs
under a 20 s ``SIGALRM`` that turns a hang into a failure. Work is bounded with ``tracemalloc``
(peak Python allocations), never with a clock.
"""

from __future__ import annotations

import json
import os
import signal
import tracemalloc
from pathlib import Path

import pytest

from powerball_pin.cli import main
from powerball_pin.errors import PowerballError
from powerball_pin.export.urdf_export import camera_from_file, marker_frames_from_file
from powerball_pin.measurement.dataset import load_dataset
from powerball_pin.measurement.logs import RecordingError
from powerball_pin.measurement.readers.formats import read_tracker_file
from powerball_pin.measurement.readers.project_csv import read_joint_log
from powerball_pin.measurement.simulator import SimulationSettings, simulate_dataset
from powerball_pin.model.model_file import default_model, load_model, save_model
from powerball_pin.visualization.calibration_files import (
    CALIBRATED_FILE,
    load_calibration_view_data,
)


@pytest.fixture
def no_hang():
    def fail(*_):
        raise AssertionError("the reader blocked")

    previous = signal.signal(signal.SIGALRM, fail)
    signal.alarm(20)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, previous)


@pytest.mark.parametrize("reader", ["model", "joint log", "tracker", "camera", "markers",
                                    "detect", "c3d"])
def test_a_fifo_is_refused_before_anything_blocks(tmp_path, no_hang, reader):
    fifo = tmp_path / ("take.c3d" if reader == "c3d" else "fifo")
    os.mkfifo(fifo)
    call = {
        "model": lambda: load_model(fifo),
        "joint log": lambda: read_joint_log(fifo),
        "tracker": lambda: read_tracker_file(fifo, "motive"),
        "camera": lambda: camera_from_file(fifo),
        "markers": lambda: marker_frames_from_file(fifo),
        "detect": lambda: read_tracker_file(fifo),
        "c3d": lambda: read_tracker_file(fifo, "c3d"),
    }[reader]
    if reader == "c3d":
        pytest.importorskip("c3d")
    with pytest.raises(PowerballError, match="FIFO"):
        call()


def test_a_device_is_refused_by_its_kind_not_read(tmp_path):
    zero = tmp_path / "zero"
    try:
        os.mknod(zero, 0o666 | 0o020000, os.makedev(1, 5))  # a character device like /dev/zero
    except (PermissionError, OSError):
        pytest.skip("mknod of a character device is not allowed here")
    tracemalloc.start()
    with pytest.raises(PowerballError, match="character device"):
        load_model(zero)
    with pytest.raises(PowerballError, match="character device"):
        read_joint_log(zero)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 1_000_000


def test_the_budget_is_counted_while_reading_not_taken_from_stat(tmp_path):
    from powerball_pin.input_files import InputFileError, read_input

    maps = Path("/proc/self/maps")  # a regular file whose stat size is 0
    if not maps.exists() or maps.stat().st_size != 0:
        pytest.skip("needs Linux /proc")
    with pytest.raises(InputFileError, match="larger than the 64 bytes"):
        read_input(maps, budget=64)
    small = tmp_path / "small.txt"
    small.write_bytes(b"x" * 64)
    assert read_input(small, budget=64) == b"x" * 64


def test_a_long_line_costs_at_most_the_line_limit(tmp_path):
    """A 1 GB NUL file as Qualisys TSV peaked at 9.47 GB; a 6 MB line without a newline is refused
    within one line limit of memory."""
    LINE_BYTES = 1024 * 1024
    path = tmp_path / "one-line.tsv"
    path.write_bytes(b"NO_OF_FRAMES\t" + b"7" * (6 * LINE_BYTES))
    tracemalloc.start()
    with pytest.raises(RecordingError, match="longer than"):
        read_tracker_file(path, "qualisys")
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 4 * LINE_BYTES


@pytest.mark.parametrize("encoding", ["utf-16", "latin-1"])
def test_a_text_file_in_another_encoding_is_one_line(tmp_path, encoding):
    path = tmp_path / "joints.csv"
    path.write_bytes("timestamp_ns,q1,q2,q3,q4,q5,q6\n0,1,2,3,4,5,6 # é\n".encode(encoding))
    with pytest.raises(RecordingError, match="UTF-8") as raised:
        read_joint_log(path)
    assert "\n" not in str(raised.value)


# --- dataset.json ---------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def dataset_dir(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("bounded-dataset") / "static"
    simulate_dataset(SimulationSettings(seed=4, sequence="static-poses", pose_count=8)).write(path)
    return path


def edited(dataset_dir: Path, tmp_path: Path, **changes) -> Path:
    copy = tmp_path / "copy"
    copy.mkdir()
    for file in dataset_dir.iterdir():
        (copy / file.name).write_bytes(file.read_bytes())
    metadata = json.loads((copy / "dataset.json").read_text())
    metadata.update(changes)
    (copy / "dataset.json").write_text(json.dumps(metadata))
    return copy


@pytest.mark.parametrize("key, name", [("joints", "/etc/passwd"), ("tracker", "../outside.csv"),
                                       ("model_file", "/etc/hostname")])
def test_dataset_json_cannot_name_a_file_outside_its_directory(dataset_dir, tmp_path, key, name):
    (tmp_path / "outside.csv").write_text("TOKEN-7f3a\n")
    copy = edited(dataset_dir, tmp_path, **{key: name})
    with pytest.raises(PowerballError, match="outside the dataset directory") as raised:
        load_dataset(copy).nominal_model()
    assert "TOKEN-7f3a" not in str(raised.value) and "root:" not in str(raised.value)


@pytest.mark.parametrize("key, value", [("joint_rate_hz", "1e400"), ("tracker_rate_hz", "0"),
                                        ("joint_rate_hz", "-100.0")])
def test_dataset_rates_must_be_positive_and_finite(dataset_dir, tmp_path, key, value):
    copy = edited(dataset_dir, tmp_path, **{key: "RATE"})
    path = copy / "dataset.json"
    path.write_text(path.read_text().replace('"RATE"', value))  # 1e400 parses as infinity
    with pytest.raises(PowerballError, match=f"'{key}' must be a positive finite rate"):
        load_dataset(copy)


def test_dataset_units_that_contradict_the_reading_are_refused(dataset_dir, tmp_path):
    copy = edited(dataset_dir, tmp_path, units={"angle": "deg", "length": "m"})
    with pytest.raises(PowerballError, match=r"units\.angle is 'deg'.*--angle-unit"):
        load_dataset(copy)
    assert load_dataset(copy, angle_unit="deg").joints is not None


# --- camera, marker and report loaders: the hardened loader --------------------------------------
BOMB = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{chr(98 + i)}: &{chr(98 + i)} [*{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, "
    f"*{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, "
    f"*{chr(97 + i)}, *{chr(97 + i)}]\n"
    for i in range(9)
)


@pytest.mark.parametrize("loader", ["camera", "markers"])
@pytest.mark.parametrize("content, expected", [
    (BOMB.encode(), "expands to more than"),
    (b"[" * 5000 + b"]" * 5000, "nest"),
    ("transform_world_to_camera: é".encode("latin-1"), "not UTF-8"),
    ("transform_world_to_camera: 1".encode("utf-16"), "not UTF-8"),
], ids=["alias bomb", "deep", "latin-1", "utf-16"])
def test_camera_and_marker_files_go_through_the_hardened_loader(tmp_path, loader, content,
                                                                 expected):
    path = tmp_path / "camera.yaml"
    path.write_bytes(content)
    tracemalloc.start()
    with pytest.raises(PowerballError, match=expected) as raised:
        (camera_from_file if loader == "camera" else marker_frames_from_file)(path)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert "\n" not in str(raised.value)
    assert peak < 50_000_000  # the bomb expands to 10^10 values unbounded


@pytest.mark.parametrize("content, expected", [
    (b"[" * 5000 + b"]" * 5000, "nested more than"),
    ('{"a": "é"}'.encode("utf-16"), "not UTF-8"),
    (b'{"a": NaN}', "not a JSON number"),
], ids=["deep", "utf-16", "nan"])
def test_view_calibration_reads_report_json_through_the_hardened_loader(tmp_path, content,
                                                                        expected):
    calibration = tmp_path / "cal"
    calibration.mkdir()
    (calibration / "report.json").write_bytes(content)
    save_model(default_model(), calibration / CALIBRATED_FILE)
    with pytest.raises(PowerballError, match=expected):
        load_calibration_view_data(calibration)


def test_a_report_json_that_is_a_fifo_is_refused_by_view_calibration(tmp_path, no_hang):
    calibration = tmp_path / "cal"
    calibration.mkdir()
    os.mkfifo(calibration / "report.json")
    save_model(default_model(), calibration / CALIBRATED_FILE)
    with pytest.raises(PowerballError, match="FIFO"):
        load_calibration_view_data(calibration)


def test_a_nul_only_joint_log_is_one_line_in_convert(tmp_path, capsys, dataset_dir):
    joints = tmp_path / "nul.csv"
    joints.write_bytes(b"\0" * 10_000)
    code = main(["convert", "--joints", str(joints), "--tracker", str(dataset_dir / "tracker.csv"),
                 "-o", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and "NUL byte" in err and len(err.strip().splitlines()) == 1, err


def test_open_input_reads_like_open_for_regular_files(tmp_path):
    from powerball_pin.input_files import open_input

    path = tmp_path / "rows.csv"
    path.write_bytes("\ufeffa,b\r\n1,2\n".encode())
    with open_input(path, 1000, text=True) as handle:
        assert handle.read() == "a,b\r\n1,2\n"
    with open_input(path, 1000) as handle:
        handle.seek(3)
        assert handle.read(3) == b"a,b"


def test_a_deep_dh_json_is_one_line_not_a_recursion_error(tmp_path):
    from powerball_pin.export.dh_json import read_dh_json

    path = tmp_path / "dh.json"
    path.write_bytes(b'{"joints": ' + b"[" * 100_000 + b"]" * 100_000 + b"}")
    with pytest.raises(PowerballError, match="nested more than"):
        read_dh_json(path)
