"""Arguments and loading of joint and tracker recordings, shared by ``powerball calibrate`` and
``powerball convert``.

``--joints`` takes the project's joint CSV or a ROS bag (a ``.bag`` file or a ROS 2 bag
directory, ``--joint-topic`` to choose the JointState topic). ``--tracker`` takes any
format of :mod:`powerball_pin.measurement.readers.formats` (``--tracker-format``, default
detected from the file's header, and the detection is printed). ``--markers A,B,C``
selects and orders markers by name.

Time bases: a tracker export with an absolute capture start keeps it; one without (or
one whose absolute time does not come near the joint log) is shifted so that its first
frame is at the joint log's first sample, and the delay estimate then absorbs the
difference (both are printed). A laser-tracker point list is paired with the joint log
row by row (one joint row per pose) and calibrated as static poses.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import CliError

TRACKER_FORMAT_CHOICES = ("auto", "csv", "motive", "vicon", "qualisys", "c3d", "points", "rosbag")


def add_recording_arguments(parser: argparse.ArgumentParser) -> None:
    """``--joints``, ``--joint-topic``, ``--tracker``, ``--tracker-format``, ``--markers`` and the
    unit flags."""
    parser.add_argument(
        "--joints",
        metavar="FILE",
        help="joint log: the project's CSV (timestamp_ns,q1..q6[,dq1..dq6]) or a ROS bag "
        "(sensor_msgs/JointState)",
    )
    parser.add_argument(
        "--joint-topic",
        metavar="TOPIC",
        default=None,
        help="JointState topic when --joints is a ROS bag (default: the only one)",
    )
    parser.add_argument(
        "--tracker",
        metavar="FILE",
        help="tracker recording: the project's CSV, an OptiTrack Motive CSV, a Vicon Nexus CSV, a "
        "Qualisys TSV, a C3D file, a laser-tracker point list or a ROS bag",
    )
    parser.add_argument(
        "--tracker-format",
        choices=TRACKER_FORMAT_CHOICES,
        default="auto",
        help="format of --tracker (default auto: detected from the file's header and printed)",
    )
    parser.add_argument(
        "--markers",
        metavar="A,B,C",
        default=None,
        help="use these markers, in this order (names as in the tracker file)",
    )
    parser.add_argument(
        "--angle-unit", choices=("rad", "deg"), default="rad", help="joint log angle unit"
    )
    parser.add_argument(
        "--length-unit",
        choices=("m", "cm", "mm"),
        default=None,
        help="tracker length unit (default: the unit the file states; metres for the project's "
             "CSV)",
    )


@dataclass
class Recordings:
    """Loaded logs, whether they are static poses, and what was read (for report.json)."""

    joints: Any
    tracker: Any
    static: bool = False
    source: dict[str, Any] = field(default_factory=dict)


def marker_list(text: str | None) -> list[str] | None:
    """``A,B,C`` -> ["A", "B", "C"]; None stays None; empty names are a CliError."""
    if text is None:
        return None
    names = [name.strip() for name in text.split(",")]
    if not all(names):
        raise CliError(
            f"--markers {text[:60]!r}: empty marker name (give names separated by commas)"
        )
    return names


def select_markers(args: argparse.Namespace, tracker: Any, source: object) -> Any:
    """``tracker`` restricted to and ordered by ``--markers`` (unchanged without it)."""
    names = marker_list(args.markers)
    return tracker if names is None else tracker.select_markers(names, str(source))


def is_bag(path: str) -> bool:
    file = Path(path)
    return file.is_dir() or file.suffix.lower() in (".bag", ".db3", ".mcap")


def read_joints(args: argparse.Namespace) -> Any:
    """The joint log named by ``--joints`` (CSV or ROS bag)."""
    from ..measurement.readers.project_csv import read_joint_log

    if is_bag(args.joints):
        from ..measurement.readers.rosbag import read_rosbag_joint_log

        return read_rosbag_joint_log(args.joints, topic=args.joint_topic)
    if args.joint_topic is not None:
        raise CliError(
            f"--joint-topic is for ROS bags; {args.joints} is read as the project's joint CSV"
        )
    return read_joint_log(args.joints, angle_unit=args.angle_unit)


def read_recordings(
    args: argparse.Namespace,
    say: Callable[[str], None],
    joints_required: bool = True,
    max_delay_s: float = 10.0,
) -> Recordings:
    """Read ``--joints`` and ``--tracker``, convert the tracker's time base, select ``--markers``.
    """
    from ..measurement.logs import TrackerLog
    from ..measurement.readers.formats import FORMAT_TITLES, read_tracker_file

    if not args.tracker or (joints_required and not args.joints):
        raise CliError("give a DATASET_DIR, or both --joints FILE and --tracker FILE")
    joints = read_joints(args) if args.joints else None
    export, detected = read_tracker_file(args.tracker, args.tracker_format, args.length_unit)
    how = "detected from its header" if detected else "as given by --tracker-format"
    say(f"tracker file {args.tracker}: {FORMAT_TITLES[export.format]} ({how})")
    notes = list(export.notes)
    if joints is not None and export.format == "points":  # the poses take the joint log's times
        notes = [note for note in notes if not note.startswith("time:")] + [
            "time: the joint log's timestamps, pose k at joint row k"
        ]
    for note in notes:
        say(f"  {note}")
    tracker = select_markers(args, export.log, args.tracker)
    say(f"  markers: {', '.join(tracker.marker_names)}; {len(tracker)} frames")
    source: dict[str, Any] = {
        "joints": args.joints,
        "tracker": args.tracker,
        "tracker_format": export.format,
        "tracker_format_detected": detected,
        "tracker_notes": notes,
    }
    static = False
    if joints is not None and export.format == "points":
        if len(joints) != len(tracker):
            raise CliError(
                f"{args.tracker}: {len(tracker)} poses but the joint log {args.joints} has "
                f"{len(joints)} "
                f"rows; a point list needs one joint row per pose, in pose order"
            )
        tracker = TrackerLog(
            joints.timestamps_ns, tracker.marker_names, tracker.positions, tracker.quaternions
        )
        static = True
        say("  static poses: pose k paired with joint row k (its timestamp)")
    elif joints is not None and export.format not in (
        "csv",
        "rosbag",
    ):  # those share the joint log's clock
        shift = _time_shift(joints, tracker, export.absolute_start, max_delay_s)
        if shift:
            tracker = TrackerLog(
                tracker.timestamps_ns + shift,
                tracker.marker_names,
                tracker.positions,
                tracker.quaternions,
            )
            reason = (
                "the export has no absolute start"
                if not export.absolute_start
                else "its absolute time does not come within the delay search of the joint log"
            )
            say(
                f"  {reason}: its first frame is placed at the joint log's first sample "
                f"(shift {shift * 1e-9:+.3f} s); the delay estimate absorbs the difference"
            )
            source["tracker_time_shift_ns"] = int(shift)
    return Recordings(joints, tracker, static, source)


def _time_shift(joints: Any, tracker: Any, absolute: bool, max_delay_s: float) -> int:
    """ns to add to the tracker times: 0 when they already share the joint log's clock."""
    start, stop = int(joints.timestamps_ns[0]), int(joints.timestamps_ns[-1])
    first, last = int(tracker.timestamps_ns[0]), int(tracker.timestamps_ns[-1])
    margin = int(max_delay_s * 1e9)
    if absolute and first <= stop + margin and last >= start - margin:
        return 0
    return start - first
