"""Issue 25, the rest: frame-tree limits and a linear Kinematics build, well-formed XML whatever the
model name, IK on extreme arguments, damaged C3D / Motive / joint-log files, and the minor items
(IPv6 host, velocity scale, one-line errors). The fuzz cases for C3D and Motive rotations are at
the end, with work bounds.
"""

from __future__ import annotations

import os
import subprocess
import sys
import xml.dom.minidom
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from vendor_files import write_c3d, write_motive

from powerball_pin.cli import main
from powerball_pin.measurement.logs import RecordingError, TrackerLog
from powerball_pin.measurement.readers.formats import read_tracker_file
from powerball_pin.model.kinematics import Kinematics
from powerball_pin.model.model_file import (
    ModelFileError,
    default_model,
    model_from_yaml,
    model_to_yaml,
    save_model,
)
from powerball_pin.model.robot_model import FixedFrame
from powerball_pin.model.urdf import urdf_from_model

BASE = model_to_yaml(default_model())
MAX_FRAME_DEPTH = 32  # powerball_pin.model.model_file.MAX_FRAME_DEPTH
FIXTURES = [HealthCheck.function_scoped_fixture]


def one_error_line(capsys, command: str) -> str:
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"powerball {command}: error: "), err
    return lines[0]


# --- frame trees -----------------------------------------------------------------------------
def test_a_frame_chain_deeper_than_the_limit_is_one_line_not_a_segfault():
    frames = "".join(
        f"  f{i}: {{parent: {'dh_flange' if i == 0 else f'f{i - 1}'}, xyz: [0, 0, 0.001]}}\n"
        for i in range(400)  # the 4,000 crashed fk (exit 139); the limit stops at 33
    )
    with pytest.raises(ModelFileError, match=f"more than the {MAX_FRAME_DEPTH} accepted") as error:
        model_from_yaml(BASE + "frames:\n" + frames, "deep.yaml")
    assert f"frames.f{MAX_FRAME_DEPTH}.parent" in str(error.value)


def test_more_frames_than_the_limit_is_one_line(monkeypatch):
    from powerball_pin.model import model_file

    monkeypatch.setattr(model_file, "MAX_FRAMES", 10)
    frames = "".join(f"  f{i}: {{xyz: [0, 0, 0.001]}}\n" for i in range(11))
    with pytest.raises(ModelFileError, match="11 frames, more than the 10 accepted"):
        model_from_yaml(BASE + "frames:\n" + frames, "many.yaml")


def test_fixed_frames_are_not_pinocchio_frames_and_match_the_full_urdf():
    """The build is linear because Pinocchio's frame list does not grow with the model's frames
    (its addFrame searches all of them); poses and Jacobians agree with the full-URDF model."""
    rng = np.random.default_rng(25)
    nominal = default_model()
    frames, parents = [], ["dh_flange"]
    for i in range(300):
        transform = np.eye(4)
        transform[:3, 3] = rng.uniform(-0.05, 0.05, 3)
        angle = rng.uniform(-1, 1)
        transform[:2, :2] = [[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]]
        parent = parents[int(rng.integers(len(parents)))] if i % 3 else "dh_flange"
        frames.append(FixedFrame(f"tool_{i}", parent, transform))
        parents.append(f"tool_{i}")
    model = nominal.with_frames(tuple(frames))
    kinematics, plain = Kinematics(model), Kinematics(nominal)
    assert kinematics.model.nframes == plain.model.nframes
    for q in model.random_configurations(5, rng):
        for name in ("tool_0", "tool_150", "tool_299"):
            np.testing.assert_allclose(kinematics.transform_frame_to_world(q, name),
                                       kinematics.transform_frame_to_world_reference(q, name),
                                       atol=1e-12)
            for reference in ("local", "local_world_aligned"):
                np.testing.assert_allclose(
                    kinematics.frame_jacobian(q, name, reference),
                    kinematics.frame_jacobian_reference(q, name, reference), atol=1e-12)
        batch = kinematics.transforms_frame_to_world(q[None], "tool_299")[0]
        np.testing.assert_allclose(batch, kinematics.transform_frame_to_world(q, "tool_299"))
    from powerball_pin.visualization.arm import visual_geometry

    drawn = {g.name for g in visual_geometry(kinematics).geometryObjects}
    assert {"tool_0_0", "tool_299_0"} <= drawn  # the views still draw every frame


# --- XML -------------------------------------------------------------------------------------
EVIL_NAMES = ["a--b", "x --> <!DOCTYPE r [<!ENTITY a \"b\">]><robot name=\"y\"> <!--", "tail-",
              "<&>\"'"]


@pytest.mark.parametrize("name", EVIL_NAMES)
def test_urdf_and_mjcf_are_well_formed_whatever_the_model_name(name, tmp_path):
    model = default_model()
    model = type(model)(name=name, joints=model.joints,
                        transform_base_to_world=model.transform_base_to_world)
    document = xml.dom.minidom.parseString(urdf_from_model(model))
    assert document.doctype is None and document.documentElement.getAttribute("name") == name
    pytest.importorskip("mujoco")
    from powerball_pin.export.mjcf import mjcf_from_model

    text = mjcf_from_model(model).xml
    assert xml.dom.minidom.parseString(text).doctype is None


# --- IK arguments ----------------------------------------------------------------------------
POSE = ["--xyz", "0.3", "0.1", "0.5", "--quat-wxyz", "0", "1", "0", "0"]


@pytest.mark.parametrize("extra, expected", [
    (["--previous", "1e308", "0", "0", "0", "0", "0"], "--previous: joint 1 is 1e+308 rad"),
    (["--previous", "0", "0", "1e10", "0", "0", "0"], "--previous: joint 3 is 1e+10 rad"),
])
def test_ik_refuses_previous_angles_far_outside_the_limits(capsys, extra, expected):
    assert main(["ik", *POSE, *extra]) == 2
    assert expected in one_error_line(capsys, "ik")


def test_ik_refuses_a_target_beyond_any_reach(capsys):
    assert main(["ik", "--xyz", "1e300", "1e300", "1e300", "--quat-wxyz", "1", "0", "0", "0",
                 "--all", "--json"]) == 2
    assert "--xyz: a coordinate of 1e+300 m" in one_error_line(capsys, "ik")
    matrix = ["1", "0", "0", "5000", "0", "1", "0", "0", "0", "0", "1", "0", "0", "0", "0", "1"]
    assert main(["ik", "--matrix", *matrix]) == 2
    assert "--matrix: a coordinate of 5000 m" in one_error_line(capsys, "ik")


def test_ik_with_an_in_range_previous_still_solves(capsys):
    assert main(["ik", *POSE, "--previous", "0.1", "0.2", "0.3", "0.1", "0.2", "0.3"]) == 0


# --- damaged files ---------------------------------------------------------------------------
def tracker_log(frames: int = 200, markers: int = 2, quaternions: bool = False) -> TrackerLog:
    rng = np.random.default_rng(1)
    positions = rng.uniform(-0.5, 0.5, (frames, markers, 3)) + np.array([0.0, 0.0, 2.0])
    rotation = None
    if quaternions:
        rotation = rng.normal(size=(frames, markers, 4))
        rotation /= np.linalg.norm(rotation, axis=2, keepdims=True)
    stamps = (np.arange(frames) * 10_000_000).astype(np.int64)
    return TrackerLog(stamps, [f"m{k}" for k in range(markers)], positions, rotation)


@pytest.fixture(scope="module")
def c3d_file(tmp_path_factory) -> Path:
    pytest.importorskip("c3d")
    path = tmp_path_factory.mktemp("c3d") / "take.c3d"
    write_c3d(path, tracker_log(40), 100.0)
    return path


def test_a_c3d_cut_to_half_is_refused_not_read_short(c3d_file, tmp_path):
    data = c3d_file.read_bytes()
    cut = tmp_path / "cut.c3d"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(RecordingError, match="cut short"):
        read_tracker_file(cut, "c3d")
    assert len(read_tracker_file(c3d_file, "c3d")[0].log) == 40


def test_a_c3d_last_frame_field_of_65535_is_refused(c3d_file, tmp_path):
    data = bytearray(c3d_file.read_bytes())
    data[8:10] = (65535).to_bytes(2, "little")  # header word 5: the last frame
    damaged = tmp_path / "last.c3d"
    damaged.write_bytes(bytes(data))
    with pytest.raises(RecordingError, match="damaged last-frame field"):
        read_tracker_file(damaged, "c3d")


def motive_with_rotation(tmp_path: Path, value: str, row: int = 3) -> Path:
    path = tmp_path / "take.csv"
    write_motive(path, tracker_log(20, 1, quaternions=True), 100.0, rigid_body="tool")
    lines = path.read_text().splitlines()
    header_rows = 7
    cells = lines[header_rows + row].split(",")
    cells[2] = value  # Rotation X of the rigid body
    lines[header_rows + row] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("value", ["1e308", "inf", "-inf", "2.5", "0"])
def test_a_motive_rotation_that_is_not_a_unit_quaternion_is_refused(tmp_path, value):
    path = motive_with_rotation(tmp_path, value)
    with pytest.raises(RecordingError, match=r"line 11: .*not a unit quaternion"):
        read_tracker_file(path, "motive")


# --- minor -----------------------------------------------------------------------------------
def test_a_tiny_velocity_scale_is_refused_before_the_bus(capsys):
    assert main(["arm", "run-sequence", "--interface", "virtual", "--channel", "unused",
                 "--velocity-scale", "1e-300"]) == 2
    assert "--velocity-scale must be in [0.01, 1]" in one_error_line(capsys, "arm")


def test_an_error_naming_a_value_with_a_newline_stays_one_line(capsys, tmp_path):
    model = tmp_path / "m.yaml"
    save_model(default_model(), model)
    assert main(["fk", "--model", str(model), "--frame", "marker\n1", "0", "0", "0", "0", "0",
                 "0"]) == 2
    assert "marker\\n1" in one_error_line(capsys, "fk")
    from powerball_pin.cli import error_line

    assert error_line(ValueError("a\r\nb\x1bc")) == "a\\r\\nb\\x1bc"


def test_view_serves_on_an_ipv6_loopback_host(tmp_path):
    import socket

    try:
        socket.socket(socket.AF_INET6).bind(("::1", 0))
    except OSError:
        pytest.skip("no IPv6 loopback here")
    pytest.importorskip("meshcat")
    server = subprocess.Popen(
        [sys.executable, "-m", "powerball_pin.visualization.meshcat_server", "--host", "::1",
         "--parent-pid", str(os.getpid())],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
        cwd=Path(__file__).parent.parent)
    try:
        lines = [server.stdout.readline().strip() for _ in range(2)]
    finally:
        server.kill()
        server.wait()
    assert lines[0].startswith("zmq_url=tcp://127.0.0.1:"), lines  # the command channel: loopback
    assert lines[1].startswith("web_url=http://[::1]:"), lines


# --- fuzz: C3D bytes and Motive rotations, with work bounds -----------------------------------
@settings(max_examples=30, deadline=None, suppress_health_check=FIXTURES)
@given(position=st.integers(0, 600), byte=st.integers(0, 255), cut=st.booleans())
def test_fuzz_c3d_damage_is_a_recording_error_or_a_full_read(c3d_file, tmp_path, position, byte,
                                                             cut):
    data = bytearray(c3d_file.read_bytes())
    data[position % len(data)] = byte
    if cut:
        data = data[: len(data) - 1 - position]
    path = tmp_path / "fuzz.c3d"
    path.write_bytes(bytes(data))
    import tracemalloc

    tracemalloc.start()
    try:
        export = read_tracker_file(path, "c3d")[0]
    except RecordingError as error:
        assert "\n" not in str(error)
    else:
        assert len(export.log) <= 65535 and np.all(np.isfinite(export.log.positions)
                                                   | np.isnan(export.log.positions))
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    assert peak < 64 * len(data) + 5_000_000  # no allocation for frames the file cannot hold


@settings(max_examples=40, deadline=None, suppress_health_check=FIXTURES)
@given(value=st.one_of(st.floats(allow_nan=False), st.sampled_from(["", "1e400", "x", "nan"])),
       row=st.integers(0, 19))
def test_fuzz_motive_rotations_give_unit_quaternions_or_one_line(tmp_path, value, row):
    path = motive_with_rotation(tmp_path, str(value), row)
    try:
        export = read_tracker_file(path, "motive")[0]
    except RecordingError as error:
        assert "\n" not in str(error)
        return
    quaternions = export.log.quaternions
    assert quaternions is not None
    norms = np.linalg.norm(quaternions, axis=2)
    assert np.all(np.isnan(norms) | (np.abs(norms - 1.0) < 1e-9))
