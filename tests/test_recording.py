"""Recording formats: round trips at full precision, and a clear error for each bad input."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from powerball_pin.measurement.recording import (
    JointLog,
    JointLogWriter,
    RecordingError,
    TrackerLog,
    TruncatedRowWarning,
    read_joint_log,
    read_tracker_log,
    write_joint_log,
    write_tracker_log,
)

HEADER = "timestamp_ns,q1,q2,q3,q4,q5,q6"


def _joint_log(rng: np.random.Generator, count: int = 50, velocities: bool = True) -> JointLog:
    stamps = np.cumsum(rng.integers(1_000_000, 5_000_000, count)) + 1_700_000_000_000_000_000
    q = rng.uniform(-3, 3, (count, 6))
    dq = rng.uniform(-1, 1, (count, 6)) if velocities else None
    return JointLog(stamps, q, dq)


def _tracker_log(
    rng: np.random.Generator, count: int = 40, quaternions: bool = False
) -> TrackerLog:
    stamps = np.arange(count, dtype=np.int64) * 8_333_333 + 5
    positions = rng.normal(0, 1, (count, 3, 3))
    positions[3, 1] = np.nan
    positions[7, :] = np.nan
    quats = None
    if quaternions:
        quats = rng.normal(size=(count, 3, 4))
        quats /= np.linalg.norm(quats, axis=2, keepdims=True)
        quats[3, 1] = np.nan
    return TrackerLog(stamps, ["tool_a", "tool_b", "m3"], positions, quats)


def _write(tmp_path: Path, text: str, name: str = "log.csv") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_joint_log_round_trip_is_bit_exact(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    for velocities in (False, True):
        log = _joint_log(rng, velocities=velocities)
        write_joint_log(tmp_path / "j.csv", log, comment="simulated\nsecond line")
        back = read_joint_log(tmp_path / "j.csv")
        np.testing.assert_array_equal(back.timestamps_ns, log.timestamps_ns)
        np.testing.assert_array_equal(back.q, log.q)
        if velocities:
            np.testing.assert_array_equal(back.dq, log.dq)
        else:
            assert back.dq is None
    assert (
        (tmp_path / "j.csv").read_text().startswith("# simulated\n# second line\ntimestamp_ns,q1")
    )


def test_tracker_log_round_trip_keeps_losses(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    for quaternions in (False, True):
        log = _tracker_log(rng, quaternions=quaternions)
        write_tracker_log(tmp_path / "t.csv", log)
        back = read_tracker_log(tmp_path / "t.csv")
        assert back.marker_names == ["tool_a", "tool_b", "m3"]
        np.testing.assert_array_equal(back.timestamps_ns, log.timestamps_ns)
        np.testing.assert_array_equal(back.positions, log.positions)  # NaN == NaN here
        assert back.visible.sum() == log.visible.sum() == 40 * 3 - 1 - 3
        if quaternions:
            np.testing.assert_allclose(back.quaternions, log.quaternions, rtol=0, atol=1e-15)
        else:
            assert back.quaternions is None


def test_column_order_is_free_and_units_convert_at_the_edge(tmp_path: Path) -> None:
    path = _write(
        tmp_path, "q6,q5,q4,q3,q2,q1,timestamp_ns\n6,5,4,3,2,1,10\n60,50,40,30,20,10,20\n"
    )
    log = read_joint_log(path, angle_unit="deg")
    np.testing.assert_allclose(log.q[1], np.radians([10, 20, 30, 40, 50, 60]))
    path = _write(
        tmp_path, "timestamp_ns,a_x,a_y,a_z\n1,1500,-200,3000.5\n2,,,\n3,nan,NaN,nan\n", "t.csv"
    )
    with pytest.raises(
        RecordingError,
        match=r"t\.csv: line 2, column 'a_x': 1500 m .*millimetres.*length_unit='mm'",
    ):
        read_tracker_log(path)
    log = read_tracker_log(path, length_unit="mm")
    np.testing.assert_allclose(log.positions[0, 0], [1.5, -0.2, 3.0005])
    assert log.visible.tolist() == [[True], [False], [False]]
    with pytest.raises(ValueError, match="unknown length unit 'inch'"):
        read_tracker_log(path, length_unit="inch")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", r"empty file"),
        ("# only a comment\n", r"empty file|no header"),
        (HEADER + "\n", r"no data rows after the header \(line 1\)"),
        (
            "timestamp_ns,q1,q2,q3,q4,q5\n1,0,0,0,0,0\n",
            r"line 1: joint log is missing column\(s\) q6",
        ),
        (HEADER + ",q7\n1,0,0,0,0,0,0,0\n", r"unexpected column\(s\) q7"),
        (HEADER + ",dq1\n1,0,0,0,0,0,0,0\n", r"missing column\(s\) dq2, dq3, dq4, dq5, dq6"),
        ("timestamp_ns,q1,q1,q3,q4,q5,q6\n1,0,0,0,0,0,0\n", r"column 'q1' appears twice"),
        (
            HEADER + "\n1,0,0,0,0,0,0\n2,0,0,abc,0,0,0\n",
            r"line 3, column 'q3': 'abc' is not a number",
        ),
        (HEADER + "\n1,0,0,0,0,0,0\n2,0,0,,0,0,0\n", r"line 3, column 'q3': is empty"),
        (HEADER + "\n1,0,0,0,0,0,0\n2,0,nan,0,0,0,0\n", r"line 3, column 'q2': NaN is not allowed"),
        (HEADER + "\n1,0,0,0,0,0,inf\n", r"line 2, column 'q6': infinite"),
        (HEADER + "\n1,0,0,0,0,0,0\n2,0,0,0,0,0\n", r"line 3: has 6 cells, the header has 7"),
        (
            HEADER + "\n5,0,0,0,0,0,0\n4,0,0,0,0,0,0\n",
            r"line 3, column 'timestamp_ns': timestamp 4 goes backwards",
        ),
        (HEADER + "\n5,0,0,0,0,0,0\n5,0,0,0,0,0,0\n", r"line 3, .*repeats the previous timestamp"),
        (
            HEADER + "\n1.5,0,0,0,0,0,0\n",
            r"line 2, column 'timestamp_ns': '1.5' is not an integer .*nanoseconds",
        ),
        (
            HEADER + "\n1,0,0,0,0,0,0\n2,0,90,0,0,0,0\n",
            r"line 3, column 'q2': 90 rad .*degrees.*angle_unit='deg'",
        ),
        (
            HEADER + ",dq1,dq2,dq3,dq4,dq5,dq6\n1,0,0,0,0,0,0,0,0,45,0,0,0\n",
            r"column 'dq3': 45 rad/s .*deg/s",
        ),
    ],
)
def test_bad_joint_logs_fail_clearly(tmp_path: Path, text: str, message: str) -> None:
    path = _write(tmp_path, text, "joints.csv")
    with pytest.raises(RecordingError, match=r"joints\.csv.*" + message):
        read_joint_log(path)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("a_x,a_y,a_z\n1,2,3\n", r"missing column 'timestamp_ns'"),
        ("timestamp_ns\n1\n", r"no marker columns"),
        ("timestamp_ns,a_x,a_y\n1,0,0\n", r"missing column\(s\) a_z"),
        ("timestamp_ns,a_x,a_y,a_z,a_w\n1,0,0,0,0\n", r"unexpected column 'a_w'"),
        (
            "timestamp_ns,a_x,a_y,a_z,a_qw,a_qx\n1,0,0,0,1,0\n",
            r"partial quaternion, missing column\(s\) a_qy, a_qz",
        ),
        ("timestamp_ns,a_x,a_y,a_z\n1,0,,0\n", r"line 2: marker 'a' has only some of x, y, z"),
        (
            "timestamp_ns,a_x,a_y,a_z\n1,0,0,0\n2,0,zero,0\n",
            r"line 3, column 'a_y': 'zero' is not a number",
        ),
        (
            "timestamp_ns,a_x,a_y,a_z,a_qw,a_qx,a_qy,a_qz\n1,0,0,0,2,0,0,0\n",
            r"line 2: quaternion .* norm 2",
        ),
        (
            "timestamp_ns,a_x,a_y,a_z\n3,0,0,0\n2,0,0,0\n",
            r"line 3, column 'timestamp_ns'.*goes backwards",
        ),
    ],
)
def test_bad_tracker_logs_fail_clearly(tmp_path: Path, text: str, message: str) -> None:
    path = _write(tmp_path, text, "tracker.csv")
    with pytest.raises(RecordingError, match=r"tracker\.csv.*" + message):
        read_tracker_log(path)


def test_writer_flushes_and_a_file_cut_mid_row_reads_up_to_the_last_full_row(
    tmp_path: Path,
) -> None:
    path = tmp_path / "live.csv"
    rng = np.random.default_rng(3)
    q = rng.uniform(-1, 1, (25, 6))
    writer = JointLogWriter(path, with_velocities=True, flush_every=5, flush_interval_s=3600.0)
    for i in range(23):
        writer.append(1000 * (i + 1), q[i], -q[i])
    # without closing the writer, every row up to the last multiple of flush_every is on disk
    on_disk = read_joint_log(path)
    assert len(on_disk) == 20
    np.testing.assert_array_equal(on_disk.q, q[:20])
    np.testing.assert_array_equal(on_disk.dq, -q[:20])
    writer.close()
    assert len(read_joint_log(path)) == 23
    # simulate a crash mid-row: cut the file inside the last number
    text = path.read_text()
    cut = text[: len(text) - 7]
    path.write_text(cut)
    with pytest.warns(TruncatedRowWarning, match=r"line 24 has no end-of-line and was dropped"):
        log = read_joint_log(path)
    assert len(log) == 22
    np.testing.assert_array_equal(log.q, q[:22])


def test_writer_rejects_bad_samples(tmp_path: Path) -> None:
    with JointLogWriter(tmp_path / "w.csv") as writer:
        writer.append(10, np.zeros(6))
        with pytest.raises(ValueError, match="not after the previous 10 ns"):
            writer.append(10, np.zeros(6))
        with pytest.raises(ValueError, match="6 joint angles"):
            writer.append(20, np.zeros(5))
        with pytest.raises(ValueError, match="NaN"):
            writer.append(20, [0, 0, math.nan, 0, 0, 0])
        with pytest.raises(ValueError, match="without velocities"):
            writer.append(20, np.zeros(6), np.zeros(6))
        with pytest.raises(ValueError, match="integer nanoseconds"):
            writer.append(20.5, np.zeros(6))
        writer.append(20, np.ones(6))
    with pytest.raises(ValueError, match="closed"):
        writer.append(30, np.zeros(6))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        log = read_joint_log(tmp_path / "w.csv")
    assert log.timestamps_ns.tolist() == [10, 20]


def test_in_memory_logs_validate() -> None:
    with pytest.raises(ValueError, match="repeats"):
        JointLog(np.array([1, 1]), np.zeros((2, 6)))
    with pytest.raises(ValueError, match="shape"):
        JointLog(np.array([1, 2]), np.zeros((2, 5)))
    with pytest.raises(ValueError, match="NaN"):
        JointLog(np.array([1]), np.full((1, 6), np.nan))
    with pytest.raises(ValueError, match="repeat"):
        TrackerLog(np.array([1]), ["a", "a"], np.zeros((1, 2, 3)))
    with pytest.raises(ValueError, match="infinite"):
        TrackerLog(np.array([1]), ["a"], np.full((1, 1, 3), np.inf))


def test_quoted_cells_read_like_plain_ones(tmp_path: Path) -> None:
    plain = _write(tmp_path, HEADER + "\n1,0.5,0,0,0,0,-0.25\n2,0,0,0,0,0,1\n", "plain.csv")
    quoted = _write(tmp_path, HEADER + '\n"1","0.5",0,0,0,0,"-0.25"\n2,0,0,0,0,0,1\n', "quoted.csv")
    a, b = read_joint_log(plain), read_joint_log(quoted)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.timestamps_ns, b.timestamps_ns)


def _write_bag(
    path: Path, version: int, joints: JointLog, tracker: TrackerLog, topics: list[str]
) -> None:
    """A ROS bag written with rosbags' own writers (ROS 1 .bag or ROS 2 sqlite3 directory)."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC if version == 1 else Stores.ROS2_HUMBLE)
    types = store.types
    header = types["std_msgs/msg/Header"]
    time = types["builtin_interfaces/msg/Time"]
    if version == 1:
        from rosbags.rosbag1 import Writer

        writer, serialize = Writer(path), store.serialize_ros1
    else:
        from rosbags.rosbag2 import Writer

        writer, serialize = Writer(path, version=9), store.serialize_cdr

    def stamp(ns: int):
        return header(stamp=time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="camera", **(
            {"seq": 0} if version == 1 else {}))

    with writer:
        joint_topic = writer.add_connection(
            "/joint_states", "sensor_msgs/msg/JointState", typestore=store
        )
        pose_topics = [
            writer.add_connection(t, "geometry_msgs/msg/PoseStamped", typestore=store)
            for t in topics
        ]
        names = [
            "arm_joint_6",
            "arm_joint_1",
            "arm_joint_2",
            "arm_joint_3",
            "arm_joint_4",
            "arm_joint_5",
        ]
        order = [5, 0, 1, 2, 3, 4]  # messages list joint 6 first: the reader must reorder by name
        for ns, q, dq in zip(joints.timestamps_ns.tolist(), joints.q, joints.dq, strict=True):
            message = types["sensor_msgs/msg/JointState"](
                header=stamp(ns),
                name=names,
                position=q[order],
                velocity=dq[order],
                effort=np.zeros(0),
            )
            writer.write(joint_topic, ns + 1000, serialize(message, "sensor_msgs/msg/JointState"))
        point, quaternion, pose = (
            types["geometry_msgs/msg/Point"],
            types["geometry_msgs/msg/Quaternion"],
            types["geometry_msgs/msg/Pose"],
        )
        for n, ns in enumerate(tracker.timestamps_ns.tolist()):
            for k, connection in enumerate(pose_topics):
                if not tracker.visible[n, k]:
                    continue
                x, y, z = tracker.positions[n, k]
                w, qx, qy, qz = tracker.quaternions[n, k]
                message = types["geometry_msgs/msg/PoseStamped"](
                    header=stamp(ns),
                    pose=pose(
                        position=point(x=x, y=y, z=z), orientation=quaternion(x=qx, y=qy, z=qz, w=w)
                    ),
                )
                writer.write(
                    connection, ns + 2000, serialize(message, "geometry_msgs/msg/PoseStamped")
                )


@pytest.mark.parametrize("version", [1, 2])
def test_ros_bags_read_like_csv_logs(tmp_path: Path, version: int) -> None:
    pytest.importorskip("rosbags")
    from powerball_pin.measurement.recording import read_rosbag_joint_log, read_rosbag_tracker_log

    rng = np.random.default_rng(5)
    joints = _joint_log(rng, count=30)
    tracker = _tracker_log(rng, count=20, quaternions=True)
    path = tmp_path / ("run.bag" if version == 1 else "run")
    topics = ["/tracker/tool_a/pose", "/tracker/tool_b/pose", "/tracker/m3"]
    _write_bag(path, version, joints, tracker, topics)
    names = [f"arm_joint_{i}" for i in range(1, 7)]
    back = read_rosbag_joint_log(path, joint_names=names)
    np.testing.assert_array_equal(back.timestamps_ns, joints.timestamps_ns)
    np.testing.assert_array_equal(back.q, joints.q)
    np.testing.assert_array_equal(back.dq, joints.dq)
    assert (
        read_rosbag_joint_log(path, joint_names=names, stamp="bag").timestamps_ns[0]
        == joints.timestamps_ns[0] + 1000
    )
    seen = read_rosbag_tracker_log(path, topics=topics)
    assert seen.marker_names == ["tool_a", "tool_b", "m3"]
    frames = tracker.visible.any(axis=1)  # frame 7 lost every marker: it is not in the bag at all
    np.testing.assert_array_equal(seen.timestamps_ns, tracker.timestamps_ns[frames])
    np.testing.assert_array_equal(seen.positions, tracker.positions[frames])
    np.testing.assert_allclose(seen.quaternions, tracker.quaternions[frames], atol=1e-15)
    with pytest.raises(RecordingError, match=r"not all of"):
        read_rosbag_joint_log(path, joint_names=["a", "b", "c", "d", "e", "f"])
    with pytest.raises(RecordingError, match=r"no geometry_msgs/msg/PoseStamped topic /nope"):
        read_rosbag_tracker_log(path, topics=["/nope"])
    with pytest.raises(RecordingError, match="no such ROS bag"):
        read_rosbag_joint_log(tmp_path / "missing.bag")
