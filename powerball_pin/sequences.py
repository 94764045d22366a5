"""Joint trajectories for calibration runs, built from bounded-jerk moves (eq. 5.1).

A :class:`JointTrajectory` is a chain of :class:`Segment` s: moves (all moving
joints share one bounded-jerk time law, so a multi-joint move is a straight
line in joint space) and dwells. Two sequences:

* :func:`calibration_sequence`: the thesis's run (section 5): joints 1..6 one at
  a time from a start configuration out to an amplitude and back, dwelling
  between moves (each move records the joint that moved);
* :func:`multi_joint_sequence`: simultaneous moves of all joints through a set of
  poses (given, or random inside the limits), which conditions the calibration
  better (compare with :func:`powerball_pin.observability.observability_index`).

Joint indices in :attr:`Segment.joint` are 0-based (0 = joint 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .model import RobotModel
from .observability import ObservabilityReport, observability_index, trajectory_observability
from .profiles import BoundedJerkProfile

__all__ = [
    "DEFAULT_AMPLITUDES",
    "JointTrajectory",
    "ObservabilityReport",
    "Segment",
    "calibration_sequence",
    "multi_joint_sequence",
    "observability_index",
    "static_pose_sequence",
    "trajectory_observability",
]

DEFAULT_AMPLITUDES = np.radians([90.0, 60.0, 60.0, 90.0, 60.0, 90.0])
"""Default out-and-back amplitude per joint (rad) of :func:`calibration_sequence`."""


@dataclass(frozen=True)
class Segment:
    """One piece of a trajectory: a bounded-jerk move from ``q_start`` to ``q_end`` or a dwell.

    ``joint`` is the 0-based index of the single joint that moves, or None for a
    multi-joint move or a dwell (``kind`` tells which).
    """

    start_time: float
    duration: float
    q_start: NDArray[np.float64]
    q_end: NDArray[np.float64]
    kind: str  # "move" or "dwell"
    joint: int | None = None

    @property
    def end_time(self) -> float:
        return self.start_time + self.duration

    @property
    def profile(self) -> BoundedJerkProfile:
        """Normalised time law: position goes 0 -> 1 over the segment."""
        return BoundedJerkProfile(1.0, self.duration)


class JointTrajectory:
    """A piecewise joint trajectory q(t), dq(t) for t in [0, duration] seconds (rad, rad/s)."""

    def __init__(self, segments: list[Segment]) -> None:
        if not segments:
            raise ValueError("a trajectory needs at least one segment")
        self.segments: tuple[Segment, ...] = tuple(segments)
        self._starts = np.array([segment.start_time for segment in segments])
        self._durations = np.array([segment.duration for segment in segments])
        self._q_start = np.array([segment.q_start for segment in segments])
        self._delta = np.array([segment.q_end - segment.q_start for segment in segments])
        if np.any(self._durations <= 0):
            raise ValueError("every segment needs a positive duration")
        if not np.allclose(self._starts[1:], self._starts[:-1] + self._durations[:-1], rtol=0, atol=1e-9):
            raise ValueError("segments must follow each other without gaps")
        if not np.allclose(self._q_start[1:], self._q_start[:-1] + self._delta[:-1], rtol=0, atol=1e-12):
            raise ValueError("each segment must start where the previous one ended")

    @property
    def duration(self) -> float:
        return float(self._starts[-1] + self._durations[-1])

    @property
    def q_initial(self) -> NDArray[np.float64]:
        return self._q_start[0].copy()

    @property
    def moves(self) -> list[Segment]:
        return [segment for segment in self.segments if segment.kind == "move"]

    def segment_index(self, t: ArrayLike) -> NDArray[np.intp]:
        """Index of the segment that contains each time (clamped to the first / last)."""
        t = np.asarray(t, dtype=float)
        return np.clip(np.searchsorted(self._starts, t, side="right") - 1, 0, len(self.segments) - 1)

    def sample(self, t: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Joint positions and velocities at times ``t`` (N,) -> (N, 6), (N, 6); held constant outside."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if not np.all(np.isfinite(t)):
            raise ValueError("sample times must be finite")
        index = self.segment_index(t)
        local = t - self._starts[index]
        duration = self._durations[index]
        frequency = 1.0 / duration
        clipped = np.clip(local, 0.0, duration)
        phase = 2.0 * np.pi * frequency * clipped
        s = clipped * frequency - np.sin(phase) / (2.0 * np.pi)  # eq. 5.1 integrated, R = 1
        ds = np.where((local >= 0) & (local <= duration), frequency * (1.0 - np.cos(phase)), 0.0)
        q = self._q_start[index] + s[:, None] * self._delta[index]
        dq = ds[:, None] * self._delta[index]
        return q, dq

    def moving_joint(self, t: ArrayLike) -> NDArray[np.int64]:
        """Per time: 0-based index of the single moving joint, -1 for multi-joint moves and dwells."""
        joints = np.array([-1 if s.joint is None else s.joint for s in self.segments], dtype=np.int64)
        return joints[self.segment_index(t)]


class _Builder:
    def __init__(self, model: RobotModel, start: NDArray[np.float64], velocity_scale: float,
                 acceleration_limit: float | None, min_move_duration: float) -> None:
        if not 0.0 < velocity_scale <= 1.0:
            raise ValueError(f"velocity_scale must be in (0, 1], got {velocity_scale}")
        self.model = model
        self.velocity_limits = model.velocity_limits() * velocity_scale
        self.acceleration_limit = acceleration_limit
        self.min_move_duration = min_move_duration
        self.q = start.copy()
        self.time = 0.0
        self.segments: list[Segment] = []

    def dwell(self, duration: float) -> None:
        if duration > 0.0:
            self.segments.append(Segment(self.time, duration, self.q.copy(), self.q.copy(), "dwell"))
            self.time += duration

    def move(self, target: NDArray[np.float64], joint: int | None) -> None:
        delta = target - self.q
        if np.max(np.abs(delta)) < 1e-12:
            return
        # all joints share one time law: the slowest joint (peak speed 2|R|/T) sets T
        durations = [self.min_move_duration]
        durations += [2.0 * abs(d) / v for d, v in zip(delta, self.velocity_limits, strict=True) if d != 0.0]
        if self.acceleration_limit is not None:
            peak = float(np.max(np.abs(delta)))
            durations.append(BoundedJerkProfile.from_acceleration_limit(peak, self.acceleration_limit).duration)
        duration = max(durations)
        self.segments.append(Segment(self.time, duration, self.q.copy(), target.copy(), "move", joint))
        self.q = target.copy()
        self.time += duration

    def trajectory(self) -> JointTrajectory:
        return JointTrajectory(self.segments)


def _start(model: RobotModel, start: ArrayLike | None, margin: float) -> NDArray[np.float64]:
    q = np.zeros(model.dof) if start is None else np.asarray(start, dtype=float).reshape(-1)
    if q.shape != (model.dof,):
        raise ValueError(f"start configuration must have {model.dof} joint angles, got shape {np.shape(start)}")
    lower, upper = model.joint_limits()
    outside = np.flatnonzero((q < lower + margin) | (q > upper - margin))
    if outside.size:
        joint = int(outside[0])
        raise ValueError(f"start configuration: joint {joint + 1} at {q[joint]:.4f} rad is outside its limits "
                         f"[{lower[joint]:.4f}, {upper[joint]:.4f}] less the margin {margin} rad")
    return q


def calibration_sequence(
    model: RobotModel,
    start: ArrayLike | None = None,
    amplitudes: ArrayLike | None = None,
    dwell: float = 1.0,
    velocity_scale: float = 0.5,
    acceleration_limit: float | None = None,
    margin: float = np.radians(5.0),
    initial_dwell: float | None = None,
) -> JointTrajectory:
    """The thesis's calibration run: joints 1..6 one at a time, start -> start + amplitude -> start.

    ``amplitudes`` (rad, default :data:`DEFAULT_AMPLITUDES`) are clipped so every
    target stays ``margin`` inside the joint limits; if the requested direction
    leaves less than half the amplitude, the opposite direction is used when it
    has more room. Speed: each move's peak ``2|R|/T`` is ``velocity_scale`` times
    the model's velocity limit (and the optional ``acceleration_limit`` rad/s^2
    holds for ``2 pi |R|/T^2``). ``dwell`` seconds of rest separate the moves; the
    run starts with ``initial_dwell`` (default ``dwell``) at rest.
    """
    q0 = _start(model, start, margin)
    amplitude = DEFAULT_AMPLITUDES.copy() if amplitudes is None else np.asarray(amplitudes, dtype=float).reshape(-1)
    if amplitude.shape != (model.dof,):
        raise ValueError(f"amplitudes must have {model.dof} values (rad), got shape {amplitude.shape}")
    if not np.all(np.isfinite(amplitude)):
        raise ValueError("amplitudes must be finite")
    if dwell < 0:
        raise ValueError(f"dwell must be >= 0 s, got {dwell}")
    lower, upper = model.joint_limits()
    builder = _Builder(model, q0, velocity_scale, acceleration_limit, min_move_duration=0.2)
    builder.dwell(dwell if initial_dwell is None else initial_dwell)
    for joint in range(model.dof):
        if amplitude[joint] == 0.0:
            continue
        low, high = lower[joint] + margin, upper[joint] - margin
        reach = float(np.clip(q0[joint] + amplitude[joint], low, high) - q0[joint])
        other = float(np.clip(q0[joint] - amplitude[joint], low, high) - q0[joint])
        if abs(reach) < 0.5 * abs(amplitude[joint]) and abs(other) > abs(reach):
            reach = other
        if abs(reach) < 1e-6:
            raise ValueError(f"joint {joint + 1} cannot move from {q0[joint]:.4f} rad within its limits")
        target = q0.copy()
        target[joint] += reach
        builder.move(target, joint)
        builder.dwell(dwell)
        builder.move(q0, joint)
        builder.dwell(dwell)
    return builder.trajectory()


def _poses(model: RobotModel, poses: ArrayLike | None, count: int, rng: np.random.Generator | None,
           margin: float, range_fraction: float) -> NDArray[np.float64]:
    lower, upper = model.joint_limits()
    if poses is not None:
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        if poses.ndim != 2 or poses.shape[1] != model.dof:
            raise ValueError(f"poses must have shape (N, {model.dof}), got {poses.shape}")
        bad = ~model.within_limits(poses)
        if np.any(bad):
            raise ValueError(f"pose {int(np.argmax(bad))} is outside the joint limits")
        return poses
    if count < 1:
        raise ValueError(f"need at least one pose, got count={count}")
    if not 0.0 < range_fraction <= 1.0:
        raise ValueError(f"range_fraction must be in (0, 1], got {range_fraction}")
    rng = np.random.default_rng(0) if rng is None else rng
    centre = 0.5 * (lower + upper)
    half = 0.5 * (upper - lower) * range_fraction - margin
    return rng.uniform(centre - half, centre + half, size=(count, model.dof))


def multi_joint_sequence(
    model: RobotModel,
    poses: ArrayLike | None = None,
    count: int = 12,
    rng: np.random.Generator | None = None,
    start: ArrayLike | None = None,
    dwell: float = 1.0,
    velocity_scale: float = 0.5,
    acceleration_limit: float | None = None,
    margin: float = np.radians(5.0),
    range_fraction: float = 0.7,
    return_to_start: bool = True,
) -> JointTrajectory:
    """Simultaneous moves of all joints from ``start`` through ``poses`` (and back), dwelling at each.

    Without ``poses``, ``count`` poses are drawn uniformly from the central
    ``range_fraction`` of each joint's range (less ``margin``) with ``rng``
    (default: seed 0). Each move is a straight line in joint space timed by the
    slowest joint (peak speed ``velocity_scale`` times its limit).
    """
    q0 = _start(model, start, margin)
    targets = _poses(model, poses, count, rng, margin, range_fraction)
    builder = _Builder(model, q0, velocity_scale, acceleration_limit, min_move_duration=0.2)
    builder.dwell(dwell)
    for target in targets:
        builder.move(target, None)
        builder.dwell(dwell)
    if return_to_start:
        builder.move(q0, None)
        builder.dwell(dwell)
    return builder.trajectory()


def static_pose_sequence(
    model: RobotModel,
    poses: ArrayLike | None = None,
    count: int = 30,
    rng: np.random.Generator | None = None,
    dwell: float = 2.0,
    velocity_scale: float = 0.5,
    margin: float = np.radians(5.0),
    range_fraction: float = 0.7,
) -> JointTrajectory:
    """Stop-and-measure run for a laser tracker: like :func:`multi_joint_sequence` with longer dwells.

    The measurements are the dwell segments (``kind == "dwell"``) after each move.
    """
    return multi_joint_sequence(model, poses=poses, count=count, rng=rng, dwell=dwell,
                                velocity_scale=velocity_scale, margin=margin, range_fraction=range_fraction,
                                return_to_start=False)
