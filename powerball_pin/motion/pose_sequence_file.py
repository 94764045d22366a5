"""A static-pose sequence file: the poses a campaign measures, for ``powerball arm run-sequence``.

JSON, one object::

    {"format": "powerball-pin static-pose sequence", "version": 1,
     "model": "<model name>", "units": "rad, s",
     "dwell_s": 2.0, "velocity_scale": 0.5,
     "poses_rad": [[q1, ..., q6], ...]}

Joint angles in radians, the dwell at each pose in seconds, the speed of each move as a fraction of
the model's velocity limits. :func:`static_pose_trajectory` turns it into the bounded-jerk moves
and dwells of :func:`powerball_pin.motion.sequences.multi_joint_sequence` (eq. 5.1), after
checking the poses against the model's limits.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..atomic_output import write_text_atomic
from ..errors import MotionError
from ..model.input_limits import InputLimitError, decode_text, load_json
from ..model.robot_model import RobotModel
from .sequences import multi_joint_sequence
from .trajectory import JointTrajectory

FORMAT = "powerball-pin static-pose sequence"
VERSION = 1


@dataclass(frozen=True)
class StaticPoseSequence:
    """Poses (N, 6) rad, the dwell at each (s), the move speed (fraction of the velocity limits)
    and the name of the model they were planned for."""

    poses: NDArray[np.float64]
    dwell_s: float
    velocity_scale: float
    model_name: str = ""


def save_static_pose_sequence(path: str | os.PathLike[str], sequence: StaticPoseSequence) -> Path:
    """Write a sequence file (complete or not at all).

    Args:
        path: the file.
        sequence: what to write.

    Returns:
        The path written.
    """
    document = {"format": FORMAT, "version": VERSION, "model": sequence.model_name,
                "units": "rad, s", "dwell_s": float(sequence.dwell_s),
                "velocity_scale": float(sequence.velocity_scale),
                "poses_rad": np.asarray(sequence.poses, dtype=float).tolist()}
    return write_text_atomic(path, json.dumps(document, indent=1) + "\n")


def _number(document: dict, key: str, path: str, low: float, high: float) -> float:
    value = document.get(key)
    if isinstance(value, bool) or not isinstance(value, int | float) or not low < value <= high:
        raise MotionError(f"{path}: key {key!r} must be a number in ({low:g}, {high:g}], "
                          f"got {value!r}")
    return float(value)


def load_static_pose_sequence(path: str | os.PathLike[str]) -> StaticPoseSequence:
    """Read a sequence file.

    Args:
        path: the file.

    Returns:
        The :class:`StaticPoseSequence`.

    Raises:
        MotionError: not this format, a missing or bad key, poses that are not (N, 6) finite
            radians (naming the file and the key or row).
        OSError: the file cannot be read.
    """
    name = str(path)
    try:
        document = load_json(decode_text(Path(path).read_bytes()))
    except (InputLimitError, UnicodeDecodeError, ValueError) as error:
        raise MotionError(f"{name}: not a static-pose sequence file ({error})") from None
    if not isinstance(document, dict) or document.get("format") != FORMAT:
        raise MotionError(f"{name}: key 'format' must be {FORMAT!r}")
    if document.get("version") != VERSION:
        raise MotionError(f"{name}: key 'version' must be {VERSION}, got "
                          f"{document.get('version')!r}")
    dwell = _number(document, "dwell_s", name, 0.0, 600.0)
    scale = _number(document, "velocity_scale", name, 0.0, 1.0)
    poses = document.get("poses_rad")
    if not isinstance(poses, list) or not poses:
        raise MotionError(f"{name}: key 'poses_rad' must be a non-empty list of 6-angle rows")
    for row, pose in enumerate(poses):
        if (not isinstance(pose, list) or len(pose) != 6
                or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in pose)):
            raise MotionError(f"{name}: poses_rad row {row} must be 6 numbers (rad)")
    return StaticPoseSequence(np.array(poses, dtype=float), dwell, scale,
                              str(document.get("model", "")))


def static_pose_trajectory(model: RobotModel, sequence: StaticPoseSequence,
                           velocity_scale: float | None = None) -> JointTrajectory:
    """The bounded-jerk moves and dwells that visit the poses of a sequence: a dwell at the first
    pose, then a move to and a dwell at each of the others
    (:func:`powerball_pin.motion.sequences.multi_joint_sequence`, not returning).

    The arm's run moves to the first pose before it starts (``Arm.run_trajectory``).

    Args:
        model: the robot (limits, velocity limits).
        sequence: the poses, dwell and speed.
        velocity_scale: overrides the sequence's speed when given, (0, 1].

    Returns:
        The trajectory.

    Raises:
        MotionError: a pose outside the model's limits (naming it and the joint), a bad speed.
    """
    poses = np.atleast_2d(np.asarray(sequence.poses, dtype=float))
    if poses.ndim != 2 or poses.shape[1] != model.dof:
        raise MotionError(f"poses must have shape (N, {model.dof}), got {poses.shape}")
    scale = sequence.velocity_scale if velocity_scale is None else velocity_scale
    lower, upper = model.joint_limits()
    outside = ~model.within_limits(poses)
    if np.any(outside):
        row = int(np.argmax(outside))
        joint = int(np.argmax((poses[row] < lower) | (poses[row] > upper)))
        raise MotionError(f"pose {row + 1}: joint {joint + 1} at {poses[row, joint]:.4f} rad is "
                          f"outside its limits [{lower[joint]:.4f}, {upper[joint]:.4f}] rad")
    return multi_joint_sequence(model, poses[1:], start=poses[0], dwell=sequence.dwell_s,
                                velocity_scale=scale, margin=0.0, return_to_start=False)
