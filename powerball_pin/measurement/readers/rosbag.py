"""ROS bags (ROS 1 ``.bag`` or ROS 2 bag directories) as joint and tracker logs.

Optional: needs the ``rosbags`` package (``pip install powerball-pin[rosbag]``); without it the
readers raise :class:`RecordingError` naming the extra. ``rosbags`` opens the bag's files by name,
so the package's bounded opener cannot count its bytes; instead every file of the bag is checked
first (:func:`powerball_pin.input_files.check_input_tree`: regular files only, :data:`BAG_BYTES`
in all) and recorded as an input of the command. JointState positions are radians and
velocities rad/s; PoseStamped positions metres, orientations read as (w, x, y, z).
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ...input_files import TABLE_BYTES, check_input_tree
from ..logs import (
    JOINT_COUNT,
    MAX_PLAUSIBLE_ANGLE_RAD,
    MAX_PLAUSIBLE_DISTANCE_M,
    JointLog,
    RecordingError,
    TrackerLog,
)

BAG_BYTES = TABLE_BYTES
"""Budget of one bag, all its files together (like every recording: 32 GiB)."""
JOINT_STATE_TYPE = "sensor_msgs/msg/JointState"
POSE_STAMPED_TYPE = "geometry_msgs/msg/PoseStamped"


@contextmanager
def _open_bag(path: str | os.PathLike[str]) -> Iterator[Any]:
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise RecordingError(
            "reading ROS bags needs the rosbags package: pip install 'powerball-pin[rosbag]' "
            "(or pip install rosbags)"
        ) from None
    bag = Path(path)
    if not bag.exists():
        raise RecordingError(f"{bag}: no such ROS bag (a ROS 1 .bag file or a ROS 2 bag directory)")
    # rosbags opens the files by name itself: before it does, the bag must be regular files within
    # the budget (a FIFO would hang it, /dev/zero never end), and they count as this command's
    # inputs (no output may overwrite them)
    check_input_tree(bag, BAG_BYTES, lambda name, problem: RecordingError(f"{name}: {problem}"))
    try:
        reader = AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        reader.open()
    except Exception as error:  # rosbags raises its own error types for unreadable bags
        raise RecordingError(f"{bag}: not a readable ROS bag: {error}") from None
    try:
        yield reader
    finally:
        reader.close()


def _stamp_ns(message: object, bag_time_ns: int, stamp: str) -> int:
    if stamp == "bag":
        return int(bag_time_ns)
    header = message.header.stamp  # type: ignore[attr-defined]
    return int(header.sec) * 1_000_000_000 + int(header.nanosec)


def _topics(reader: Any, msgtype: str, topics: list[str] | None, source: str) -> list[Any]:
    """The bag's connections (rosbags ``Connection``s; rosbags is optional, hence Any) of
    ``msgtype``, only ``topics`` when given."""
    every = reader.connections
    connections = [c for c in every if c.msgtype == msgtype]
    available = sorted({c.topic for c in connections})
    if topics is not None:
        missing = [topic for topic in topics if topic not in available]
        if missing:
            raise RecordingError(f"{source}: no {msgtype} topic {', '.join(missing)} (found: "
                                 f"{', '.join(available) or 'none'})")
        connections = [c for c in connections if c.topic in topics]
    if not connections:
        raise RecordingError(f"{source}: no {msgtype} messages in the bag")
    return connections


def _unique_stamps(stamps: NDArray[np.int64], source: str, topic: str) -> NDArray[np.intp]:
    """Indices that sort by stamp and keep the first of repeated stamps (warning if any repeat)."""
    order = np.argsort(stamps, kind="stable")
    keep = np.ones(order.size, dtype=bool)
    keep[1:] = np.diff(stamps[order]) != 0
    if not keep.all():
        warnings.warn(
            f"{source}: topic {topic}: {int((~keep).sum())} messages repeat an earlier timestamp "
            "and "
            f"were dropped",
            RuntimeWarning,
            stacklevel=3,
        )
    return order[keep]


def read_rosbag_joint_log(
    path: str | os.PathLike[str], topic: str | None = None, joint_names: list[str] | None = None,
    stamp: str = "header",
) -> JointLog:
    """Joint log from ``sensor_msgs/JointState`` messages of a ROS 1 or ROS 2 bag.

    Args:
        path: a ROS 1 ``.bag`` file or a ROS 2 bag directory.
        topic: the JointState topic (default: the only one in the bag).
        joint_names: the six joints in q1..q6 order (default: the order of the first message).
        stamp: "header" (``header.stamp``, the driver's time) or "bag" (receive time).

    Returns:
        :class:`JointLog` in radians and rad/s (velocities when every message has them), integer
        ns; messages repeating a stamp are dropped with a warning.

    Raises:
        RecordingError: an unknown stamp choice, no or several JointState topics, missing joints,
            a bag that cannot be read, or no ``rosbags`` package.
    """
    if stamp not in ("header", "bag"):
        raise RecordingError(f"stamp must be 'header' or 'bag', got {stamp!r}")
    source = str(path)
    with _open_bag(path) as reader:
        connections = _topics(reader, JOINT_STATE_TYPE, None if topic is None else [topic], source)
        topics = sorted({c.topic for c in connections})
        if len(topics) > 1:
            raise RecordingError(
                f"{source}: several JointState topics ({', '.join(topics)}); choose one with topic="
            )
        stamps: list[int] = []
        rows: list[NDArray[np.float64]] = []
        rates: list[NDArray[np.float64] | None] = []
        names = list(joint_names) if joint_names is not None else None
        for index, (connection, bag_time, raw) in enumerate(
            reader.messages(connections=connections)
        ):
            message = reader.deserialize(raw, connection.msgtype)
            message_names = list(message.name)
            if names is None:
                names = (
                    message_names
                    if message_names
                    else [f"joint_{i}" for i in range(1, JOINT_COUNT + 1)]
                )
            if len(names) != JOINT_COUNT:
                raise RecordingError(
                    f"{source}: topic {topics[0]}: {len(names)} joints {names}; give the six "
                    f"joint_names in q1..q6 order"
                )
            if message_names:
                try:
                    select = [message_names.index(name) for name in names]
                except ValueError:
                    raise RecordingError(
                        f"{source}: topic {topics[0]}: message {index} has joints {message_names}, "
                        f"not all of {names}"
                    ) from None
            else:
                select = list(range(JOINT_COUNT))
            position = np.asarray(message.position, dtype=float)
            if position.size < len(select) or max(select) >= position.size:
                raise RecordingError(
                    f"{source}: topic {topics[0]}: message {index} has {position.size} positions"
                )
            velocity = np.asarray(message.velocity, dtype=float)
            stamps.append(_stamp_ns(message, bag_time, stamp))
            rows.append(position[select])
            rates.append(velocity[select] if velocity.size == position.size else None)
    stamps_array = np.array(stamps, dtype=np.int64)
    keep = _unique_stamps(stamps_array, source, topics[0])
    q = np.array(rows)[keep]
    dq = None if any(rate is None for rate in rates) else np.array(rates)[keep]
    if not np.all(np.isfinite(q)):
        raise RecordingError(f"{source}: topic {topics[0]}: NaN or infinite joint positions")
    if np.any(np.abs(q) > MAX_PLAUSIBLE_ANGLE_RAD):
        raise RecordingError(
            f"{source}: topic {topics[0]}: joint positions up to {np.abs(q).max():g} rad look "
            f"like degrees (JointState is radians)"
        )
    if dq is not None and not np.all(np.isfinite(dq)):
        dq = None
    return JointLog(stamps_array[keep], q, dq)


def _marker_name(topic: str) -> str:
    parts = [part for part in topic.split("/") if part]
    if len(parts) > 1 and parts[-1] in ("pose", "pose_stamped", "position"):
        return parts[-2]
    return parts[-1] if parts else topic


def read_rosbag_tracker_log(
    path: str | os.PathLike[str],
    topics: list[str] | None = None,
    marker_names: list[str] | None = None,
    stamp: str = "header",
) -> TrackerLog:
    """Tracker log from ``geometry_msgs/PoseStamped`` topics of a ROS 1 or ROS 2 bag, one topic per
    marker.

    Positions in metres (the message's frame is the camera frame), orientations
    as (w, x, y, z). Frames are the union of all stamps; a marker absent at a
    stamp is NaN (lost). Marker names default to the topic names' last part
    (``/tracker/tool/pose`` -> ``tool``).

    Args:
        path: a ROS 1 ``.bag`` file or a ROS 2 bag directory.
        topics: the PoseStamped topics (default: all of them).
        marker_names: one name per topic (default: the topics' last parts).
        stamp: "header" or "bag" (receive time).

    Returns:
        :class:`TrackerLog` (m, integer ns, quaternions w x y z).

    Raises:
        RecordingError: an unknown stamp choice, no PoseStamped topic, names that do not match the
            topics, a bag that cannot be read, or no ``rosbags`` package.
    """
    if stamp not in ("header", "bag"):
        raise RecordingError(f"stamp must be 'header' or 'bag', got {stamp!r}")
    source = str(path)
    with _open_bag(path) as reader:
        connections = _topics(reader, POSE_STAMPED_TYPE, topics, source)
        topic_list = list(topics) if topics is not None else sorted({c.topic for c in connections})
        names = (
            list(marker_names)
            if marker_names is not None
            else [_marker_name(t) for t in topic_list]
        )
        if len(names) != len(topic_list) or len(set(names)) != len(names):
            raise RecordingError(
                f"{source}: marker names {names} must be unique, one per topic {topic_list}"
            )
        data: dict[str, tuple[list[int], list[list[float]]]] = {t: ([], []) for t in topic_list}
        for connection, bag_time, raw in reader.messages(connections=connections):
            message = reader.deserialize(raw, connection.msgtype)
            position, orientation = message.pose.position, message.pose.orientation
            stamps, values = data[connection.topic]
            stamps.append(_stamp_ns(message, bag_time, stamp))
            values.append(
                [
                    position.x,
                    position.y,
                    position.z,
                    orientation.w,
                    orientation.x,
                    orientation.y,
                    orientation.z,
                ]
            )
    per_topic = {}
    for topic in topic_list:
        topic_stamps = np.array(data[topic][0], dtype=np.int64)
        keep = _unique_stamps(topic_stamps, source, topic)
        per_topic[topic] = (
            topic_stamps[keep],
            np.array(data[topic][1], dtype=float).reshape(-1, 7)[keep],
        )
    all_stamps = np.unique(np.concatenate([s for s, _ in per_topic.values()]))
    frames = np.full((all_stamps.size, len(topic_list), 7), np.nan)
    for k, topic in enumerate(topic_list):
        topic_stamps, rows = per_topic[topic]
        frames[np.searchsorted(all_stamps, topic_stamps), k] = rows
    positions, quaternions = frames[..., :3], frames[..., 3:]
    if np.any(np.abs(positions[np.isfinite(positions)]) > MAX_PLAUSIBLE_DISTANCE_M):
        raise RecordingError(
            f"{source}: marker positions beyond {MAX_PLAUSIBLE_DISTANCE_M:g} m look like "
            f"millimetres (PoseStamped is metres)"
        )
    norm = np.linalg.norm(quaternions, axis=2)
    with np.errstate(invalid="ignore"):
        quaternions = np.where((norm > 0)[..., None], quaternions / norm[..., None], np.nan)
    return TrackerLog(all_stamps, names, positions, quaternions)
