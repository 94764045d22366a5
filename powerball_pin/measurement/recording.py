"""Recordings: the stable import point for logs, the project's CSV readers and writers, and ROS
bags.

The pieces live in :mod:`.logs` (``JointLog``, ``TrackerLog``, errors, units),
:mod:`.readers` (one module per file format: the project's CSV, ROS bags, OptiTrack
Motive, Vicon Nexus, Qualisys, C3D, laser-tracker point lists) and :mod:`.writers`.
This module re-exports the names the documentation shows, so
``from powerball_pin.measurement.recording import read_joint_log`` keeps working.
"""

from __future__ import annotations

from .logs import (
    ANGLE_UNITS,
    JOINT_COLUMNS,
    JOINT_COUNT,
    LENGTH_UNITS,
    MAX_PLAUSIBLE_ANGLE_RAD,
    MAX_PLAUSIBLE_DISTANCE_M,
    MAX_PLAUSIBLE_JOINT_RATE,
    POSITION_SUFFIXES,
    QUATERNION_NORM_TOLERANCE,
    QUATERNION_SUFFIXES,
    TIMESTAMP_COLUMN,
    VELOCITY_COLUMNS,
    JointLog,
    RecordingError,
    TrackerLog,
    TruncatedRowWarning,
)
from .readers.project_csv import read_joint_log, read_tracker_log
from .readers.rosbag import (
    JOINT_STATE_TYPE,
    POSE_STAMPED_TYPE,
    read_rosbag_joint_log,
    read_rosbag_tracker_log,
)
from .writers import (
    JointLogWriter,
    joint_log_header,
    tracker_log_header,
    write_joint_log,
    write_tracker_log,
)

__all__ = [
    "ANGLE_UNITS",
    "JOINT_COLUMNS",
    "JOINT_COUNT",
    "JOINT_STATE_TYPE",
    "LENGTH_UNITS",
    "MAX_PLAUSIBLE_ANGLE_RAD",
    "MAX_PLAUSIBLE_DISTANCE_M",
    "MAX_PLAUSIBLE_JOINT_RATE",
    "POSE_STAMPED_TYPE",
    "POSITION_SUFFIXES",
    "QUATERNION_NORM_TOLERANCE",
    "QUATERNION_SUFFIXES",
    "TIMESTAMP_COLUMN",
    "VELOCITY_COLUMNS",
    "JointLog",
    "JointLogWriter",
    "RecordingError",
    "TrackerLog",
    "TruncatedRowWarning",
    "joint_log_header",
    "read_joint_log",
    "read_rosbag_joint_log",
    "read_rosbag_tracker_log",
    "read_tracker_log",
    "tracker_log_header",
    "write_joint_log",
    "write_tracker_log",
]
