"""Tracker exports in each vendor's layout: read back against the simulated truth, errors, and
calibration through them."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from vendor_files import write_c3d, write_motive, write_points, write_qualisys, write_vicon

from powerball_pin.cli import main
from powerball_pin.measurement.logs import RecordingError, TrackerLog
from powerball_pin.measurement.readers.formats import detect_format, read_tracker_file
from powerball_pin.measurement.readers.project_csv import read_joint_log
from powerball_pin.measurement.simulator import SimulationSettings, simulate_dataset
from powerball_pin.measurement.writers import write_joint_log

RATE = 25.0
SETTINGS = SimulationSettings(
    seed=3,
    sequence="multi-joint",
    pose_count=3,
    tracker_rate_hz=RATE,
    joint_rate_hz=100.0,
    tracker_jitter_s=0.0,
    record_margin_s=1.0,
    joint_gap_count=0,
)
PRECISION_M = {"motive": 1e-9, "vicon": 1e-9, "qualisys": 5e-7, "c3d": 2e-7}


@pytest.fixture(scope="module")
def run():
    return simulate_dataset(SETTINGS)


@pytest.fixture(scope="module")
def exports(run, tmp_path_factory):
    directory = tmp_path_factory.mktemp("exports")
    log = run.tracker
    files = {
        "motive": directory / "take.csv",
        "vicon": directory / "trial.csv",
        "qualisys": directory / "run.tsv",
        "c3d": directory / "run.c3d",
    }
    write_motive(files["motive"], log, RATE, rigid_body="tool")
    write_vicon(files["vicon"], log, int(RATE))
    write_qualisys(files["qualisys"], log, RATE)
    try:
        write_c3d(files["c3d"], log, RATE)
    except ImportError:  # the c3d extra is not installed: its tests skip
        files["c3d"].write_bytes(b"")
    run.write(directory / "dataset")
    return directory, files


def _markers(fmt: str, log: TrackerLog) -> list[str]:
    return {
        "motive": [f"tool:{n}" for n in log.marker_names],
        "vicon": [f"Robot:{n}" for n in log.marker_names],
    }.get(fmt, list(log.marker_names))


@pytest.mark.parametrize("fmt", ["motive", "vicon", "qualisys", "c3d"])
def test_vendor_exports_read_back_as_the_simulated_tracker(run, exports, fmt):
    _, files = exports
    if fmt == "c3d":
        pytest.importorskip("c3d")
    truth = run.tracker
    assert detect_format(files[fmt]) == fmt
    export, detected = read_tracker_file(files[fmt])
    assert detected and export.format == fmt
    log = export.log.select_markers(_markers(fmt, truth))
    assert len(log) == len(truth)
    np.testing.assert_array_equal(
        log.visible, truth.visible
    )  # each format's gap convention -> lost markers
    seen = truth.visible
    assert np.abs(log.positions[seen] - truth.positions[seen]).max() <= PRECISION_M[fmt]  # mm -> m
    relative = log.timestamps_ns - log.timestamps_ns[0]
    np.testing.assert_array_equal(
        relative, truth.timestamps_ns - truth.timestamps_ns[0]
    )  # frames/rate -> ns
    if fmt in ("motive", "qualisys"):  # the export's absolute capture start is used
        assert export.absolute_start and log.timestamps_ns[0] == truth.timestamps_ns[0]
        assert any("absolute start" in note for note in export.notes)
    else:
        assert not export.absolute_start and log.timestamps_ns[0] == 0
    assert any("converted to m" in note for note in export.notes)


def test_motive_rigid_body_keeps_its_orientation_and_skips_marker_constraints(run, exports):
    _, files = exports
    export, _ = read_tracker_file(files["motive"])
    assert export.log.marker_names[0] == "tool" and "tool:Marker1" not in export.log.marker_names
    assert export.log.quaternions is not None
    seen = run.tracker.visible[:, 0]
    np.testing.assert_allclose(
        export.log.quaternions[seen, 0], np.tile([1.0, 0, 0, 0], (seen.sum(), 1))
    )
    assert np.all(np.isnan(export.log.positions[~seen, 0]))


def test_motive_meters_and_qualisys_without_frame_columns(run, tmp_path):
    log = run.tracker
    path = tmp_path / "take.csv"
    in_metres = TrackerLog(
        log.timestamps_ns, log.marker_names, log.positions * 1e-3
    )  # the writer prints x 1000
    write_motive(path, in_metres, RATE)
    path.write_text(path.read_text().replace("Length Units,Millimeters", "Length Units,Meters"))
    export, _ = read_tracker_file(path)
    assert "lengths in m (Length Units), converted to m" in export.notes
    np.testing.assert_allclose(
        export.log.positions[log.visible], log.positions[log.visible], atol=1e-6
    )
    path.write_text(path.read_text().replace("Length Units,Meters", "Length Units,Kilometers"))
    with pytest.raises(
        RecordingError, match=r"take\.csv: line 1: length unit 'Kilometers' is not one of m, cm, mm"
    ):
        read_tracker_file(path)
    far = tmp_path / "far.tsv"
    far.write_text(
        "NO_OF_FRAMES\t1\nNO_OF_MARKERS\t1\nFREQUENCY\t100\nMARKER_NAMES\ta\n1\t0\t20000\t0\t0\n"
    )
    with pytest.raises(
        RecordingError, match=r"far\.tsv: coordinates up to 2e\+04 m .*is the unit right"
    ):
        read_tracker_file(far, length_unit="m")
    path = tmp_path / "plain.tsv"
    write_qualisys(path, log, RATE, with_frame=False)
    export, _ = read_tracker_file(path)
    np.testing.assert_array_equal(export.log.visible, log.visible)
    np.testing.assert_array_equal(export.log.timestamps_ns, log.timestamps_ns)


def test_point_list_reads_as_static_poses(tmp_path):
    data = simulate_dataset(SimulationSettings(seed=4, sequence="static-poses", pose_count=12))
    positions = data.tracker.positions.copy()
    positions[2, 1] = positions[5, 0] = (
        np.nan
    )  # targets the laser tracker did not measure at those poses
    truth = TrackerLog(data.tracker.timestamps_ns, data.tracker.marker_names, positions)
    path = tmp_path / "points.csv"
    write_points(path, truth)
    export, detected = read_tracker_file(path)
    assert detected and export.format == "points"
    log = export.log
    assert log.marker_names == truth.marker_names and len(log) == len(truth)
    np.testing.assert_array_equal(log.visible, truth.visible)
    assert log.visible.sum() == truth.visible.size - 2
    seen = truth.visible
    assert np.abs(log.positions[seen] - truth.positions[seen]).max() < 1e-9
    np.testing.assert_array_equal(log.timestamps_ns, np.arange(1, len(truth) + 1) * 1_000_000_000)


@pytest.mark.parametrize(
    ("name", "text", "message"),
    [
        (
            "m.csv",
            "Format Version,1.23,Length Units,Millimeters\n\n,Type,Marker\n",
            r"m\.csv: no 'Frame,Time",
        ),
        (
            "m.csv",
            "Format Version,1.23,Length Units,Furlongs\n\n,Type,Marker,Marker,Marker\n,Name,a,a,a\n"
            ",,Position,Position,Position\nFrame,Time (Seconds),X,Y,Z\n0,0,1,2,3\n",
            r"line 1: length unit 'Furlongs'",
        ),
        (
            "m.csv",
            "Format Version,1.23,Length Units,Millimeters,Export Frame "
            "Rate,100\n\n,Type,Marker,Marker,Marker\n"
            ",Name,a,a,a\n,,Position,Position,Position\nFrame,Time "
            "(Seconds),X,Y,Z\n0,0,1,2,3\n1,0.01,1,x,3\n",
            r"m\.csv: line 8, column 'Y': 'x' is not a number",
        ),
        ("v.csv", "Trajectories\nfast\n", r"v\.csv: line 2: expected the frame rate"),
        (
            "v.csv",
            "Trajectories\n100\n,,a,,\nFrame,Sub Frame,X,Y,Z\n,,mm,mm,mm\n1,0,1,2,3\n2,0,1,2\n",
            r"v\.csv: line 7: has 4 cells, the header has 5",
        ),
        (
            "q.tsv",
            "NO_OF_FRAMES\t1\nNO_OF_MARKERS\t2\nFREQUENCY\t100\nMARKER_NAMES\ta\n1\t0\t1\t2\t3\n",
            r"q\.tsv: line 2: NO_OF_MARKERS 2 but MARKER_NAMES lists 1",
        ),
        (
            "q.tsv",
            "NO_OF_FRAMES\t1\nFREQUENCY\tEXT\nMARKER_NAMES\ta\n1\t2\t3\n",
            r"line 2: FREQUENCY 'EXT'",
        ),
        (
            "p.csv",
            "pose,name,x,y\n1,a,1,2\n",
            r"p\.csv: line 1: point list header is missing column\(s\) z",
        ),
        (
            "p.csv",
            "pose,name,x,y,z\n1,a,1,2,3\n1,a,1,2,3\n",
            r"p\.csv: line 3: point 'a' measured twice at pose 1",
        ),
        (
            "p.csv",
            "pose,name,x,y,z\n1.5,a,1,2,3\n",
            r"line 2, column 'pose': '1.5' is not an integer",
        ),
        ("x.txt", "hello,world\n1,2\n", r"x\.txt: cannot tell the tracker format"),
    ],
)
def test_malformed_exports_fail_with_file_and_line(tmp_path, name, text, message):
    path = tmp_path / name
    path.write_text(text)
    fmt = {"m": "motive", "v": "vicon", "q": "qualisys", "p": "points"}.get(name[0], "auto")
    with pytest.raises(RecordingError, match=message):
        read_tracker_file(path, fmt)


def test_c3d_reader_names_the_extra_when_the_package_is_missing(exports, monkeypatch):
    import sys

    _, files = exports
    monkeypatch.setitem(sys.modules, "c3d", None)
    with pytest.raises(
        RecordingError, match=r"needs the c3d package: pip install 'powerball-pin\[c3d\]'"
    ):
        read_tracker_file(files["c3d"], "c3d")


def test_unknown_marker_names_list_the_file_names(exports, capsys):
    directory, files = exports
    joints = str(directory / "dataset" / "joints.csv")
    code = main(
        [
            "calibrate",
            "--joints",
            joints,
            "--tracker",
            str(files["vicon"]),
            "--markers",
            "Robot:marker_1,nope",
            "-o",
            str(directory / "never"),
            "--quiet",
        ]
    )
    error = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(error) == 1
    assert (
        "no marker 'nope'; the file has Robot:marker_1, Robot:marker_2, Robot:marker_3" in error[0]
    )


def test_convert_writes_the_project_csv_and_detection_is_printed(run, exports, tmp_path, capsys):
    directory, files = exports
    out = tmp_path / "converted"
    assert (
        main(
            [
                "convert",
                "--joints",
                str(directory / "dataset" / "joints.csv"),
                "--tracker",
                str(files["qualisys"]),
                "-o",
                str(out),
            ]
        )
        == 0
    )
    printed = capsys.readouterr()
    assert "Qualisys QTM TSV (3D) (detected from its header)" in printed.err
    assert "dataset.json, joints.csv, tracker.csv" in printed.out
    metadata = json.loads((out / "dataset.json").read_text())
    assert metadata["tracker_format"] == "qualisys" and metadata["static_poses"] is False
    back, _ = read_tracker_file(out / "tracker.csv")
    np.testing.assert_array_equal(back.log.timestamps_ns, run.tracker.timestamps_ns)
    assert (
        main(["convert", "--tracker", str(files["qualisys"]), "-o", str(out)]) == 2
    )  # not empty, no --force
    assert "not empty" in capsys.readouterr().err
    bad = tmp_path / "bad.tsv"
    bad.write_text(files["qualisys"].read_text().replace("\t0.000\t", "\tzero\t", 1))
    assert main(["convert", "--tracker", str(bad), "-o", str(tmp_path / "other")]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and "bad.tsv: line" in error[0] and "'zero' is not a number" in error[0]


def _held_out(out: Path) -> float:
    return json.loads((out / "report.json").read_text())["held_out"]["after"]["rms_m"]


@pytest.fixture(scope="module")
def csv_held_out(exports):
    directory, _ = exports
    out = directory / "out_csv"
    assert (
        main(
            [
                "calibrate",
                "--joints",
                str(directory / "dataset" / "joints.csv"),
                "--tracker",
                str(directory / "dataset" / "tracker.csv"),
                "-o",
                str(out),
                "--quiet",
                "--no-plots",
            ]
        )
        == 0
    )
    return _held_out(out)


@pytest.mark.parametrize("fmt", ["motive", "vicon", "qualisys", "c3d"])
def test_calibration_through_each_format_matches_the_project_csv(run, exports, csv_held_out, fmt):
    directory, files = exports
    if fmt == "c3d":
        pytest.importorskip("c3d")
    out = directory / f"out_{fmt}"
    markers = ",".join(_markers(fmt, run.tracker))
    assert (
        main(
            [
                "calibrate",
                "--joints",
                str(directory / "dataset" / "joints.csv"),
                "--tracker",
                str(files[fmt]),
                "--markers",
                markers,
                "-o",
                str(out),
                "--quiet",
                "--no-plots",
            ]
        )
        == 0
    )
    held_out = _held_out(out)
    assert held_out < 2.0 * SETTINGS.noise_m * math.sqrt(3)
    assert held_out == pytest.approx(csv_held_out, rel=0.02)


def test_calibration_through_a_point_list_matches_the_project_csv(tmp_path):
    data = simulate_dataset(SimulationSettings(seed=4, sequence="static-poses", pose_count=40))
    data.write(tmp_path / "ds")
    write_points(tmp_path / "points.csv", data.tracker)
    joints = tmp_path / "joints.csv"
    write_joint_log(joints, data.joints)
    assert (
        main(
            ["calibrate", str(tmp_path / "ds"), "-o", str(tmp_path / "a"), "--quiet", "--no-plots"]
        )
        == 0
    )
    assert (
        main(
            [
                "calibrate",
                "--joints",
                str(joints),
                "--tracker",
                str(tmp_path / "points.csv"),
                "-o",
                str(tmp_path / "b"),
                "--quiet",
                "--no-plots",
            ]
        )
        == 0
    )
    assert _held_out(tmp_path / "b") == pytest.approx(_held_out(tmp_path / "a"), rel=0.02)
    report = json.loads((tmp_path / "b" / "report.json").read_text())
    assert report["delay_s"] == 0.0


def test_convert_reads_joints_and_poses_from_a_ros_bag(tmp_path, capsys):
    pytest.importorskip("rosbags")
    from test_recording import _joint_log, _tracker_log, _write_bag

    rng = np.random.default_rng(5)
    joints, tracker = _joint_log(rng, count=30), _tracker_log(rng, count=20, quaternions=True)
    bag = tmp_path / "run.bag"
    _write_bag(
        bag, 1, joints, tracker, ["/tracker/tool_a/pose", "/tracker/tool_b/pose", "/tracker/m3"]
    )
    out = tmp_path / "out"
    assert (
        main(
            [
                "convert",
                "--joints",
                str(bag),
                "--joint-topic",
                "/joint_states",
                "--tracker",
                str(bag),
                "--markers",
                "m3,tool_a",
                "-o",
                str(out),
            ]
        )
        == 0
    )
    assert "ROS bag (PoseStamped topics) (detected from its header)" in capsys.readouterr().err
    back, _ = read_tracker_file(out / "tracker.csv")
    assert back.log.marker_names == ["m3", "tool_a"]
    frames = tracker.visible.any(axis=1)
    np.testing.assert_array_equal(back.log.positions[:, 1], tracker.positions[frames][:, 0])
    np.testing.assert_array_equal(
        read_joint_log(out / "joints.csv").timestamps_ns, joints.timestamps_ns
    )
    assert (
        main(
            [
                "convert",
                "--joints",
                str(out / "joints.csv"),
                "--joint-topic",
                "/x",
                "--tracker",
                str(bag),
                "-o",
                str(tmp_path / "o2"),
            ]
        )
        == 2
    )
    assert "--joint-topic is for ROS bags" in capsys.readouterr().err


SMALL = simulate_dataset(
    SimulationSettings(seed=8, sequence="static-poses", pose_count=3, tracker_jitter_s=0.0)
).tracker


@pytest.mark.parametrize("fmt", ["motive", "vicon", "qualisys", "points"])
def test_damaged_exports_raise_a_recording_error_never_a_traceback(tmp_path_factory, fmt):
    """Cells and lines of a valid export replaced by hostile text: the reader reads it or raises
    RecordingError."""
    hypothesis = pytest.importorskip("hypothesis")
    from hypothesis import strategies as st

    directory = tmp_path_factory.mktemp(f"damaged_{fmt}")
    clean = directory / "clean"
    log = TrackerLog(
        np.arange(len(SMALL), dtype=np.int64) * 10_000_000, SMALL.marker_names, SMALL.positions
    )
    {
        "motive": lambda: write_motive(clean, log, 100.0, rigid_body="tool"),
        "vicon": lambda: write_vicon(clean, log, 100),
        "qualisys": lambda: write_qualisys(clean, log, 100.0),
        "points": lambda: write_points(clean, log),
    }[fmt]()
    lines = clean.read_text().splitlines()
    junk = st.sampled_from(
        [
            "",
            "nan",
            "inf",
            "-1e400",
            "1e300",
            "x",
            '"',
            "\t",
            ",",
            "0",
            "-0.5",
            "9" * 30,
            "Frame",
            "Trajectories",
            "NO_OF_FRAMES",
            "\ufeff",
            "\x00",
            "é",
        ]
    )

    @hypothesis.settings(max_examples=60, deadline=None, derandomize=True)
    @hypothesis.given(
        st.lists(
            st.tuples(st.integers(0, len(lines) - 1), st.integers(0, 40), junk),
            min_size=1,
            max_size=4,
        ),
        st.booleans(),
    )
    def check(edits, cut):
        damaged = list(lines)
        for row, cell, text in edits:
            cells = damaged[row].split("\t" if fmt == "qualisys" else ",")
            cells[cell % len(cells)] = text
            damaged[row] = ("\t" if fmt == "qualisys" else ",").join(cells)
        path = directory / "damaged"
        path.write_text(
            "\n".join(damaged[: len(damaged) - 1] if cut else damaged) + "\n", encoding="utf-8"
        )
        try:
            read_tracker_file(path, fmt)
        except RecordingError:
            pass

    check()
