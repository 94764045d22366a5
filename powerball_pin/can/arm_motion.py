"""Commanding the arm's motion and recording it: the motion half of :class:`~.arm.Arm`.

:class:`ArmMotion` is the base class of :class:`~.arm.Arm` that holds what the caller does once
the drives are enabled: velocity commands, position targets as bounded-jerk moves (eq. 5.1),
trajectories played open loop in host time (at the SYNC period), joint-log recordings, and the
newest feedback. Every command is checked against the model's limits first
(:class:`~.command_limits.CommandLimits`, one warning per clamped joint) and again by the
per-SYNC limiter of the :class:`~.sync_loop.SyncLoop`. The state it works on is the arm's,
declared below and set by ``Arm.__init__`` / ``Arm.open``. Units: rad, rad/s, s.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import CanError, CanSettingError
from ..model.robot_model import RobotModel
from .command_limits import CommandLimits
from .config import ArmConfig
from .drive import Drive
from .recorder import JointRecorder, RecordingSummary, check_writable
from .supervisor import SafetySupervisor
from .sync_loop import (
    HoldSource,
    ProfileMove,
    SyncLoop,
    Trajectory,
    TrajectorySource,
    VelocitySource,
)

logger = logging.getLogger(__name__)


class ArmMotion:
    """Motion commands, trajectories and recordings of the arm (the state is the arm's).

    Attributes:
        model: the robot (joint limits).
        config: the arm's configuration (SYNC period).
        drives: the drives, joint order (empty before ``open``).
        loop: the SYNC loop (None before ``open``).
        supervisor: the safety supervisor.
        recorder: the joint-log recorder.
        command_limits: the limits applied to commands.
        velocity_limits: (dof,) rad/s.
        acceleration_limits: (dof,) rad/s^2.
        trajectory_start_ns: host ``time.time_ns()`` of the last trajectory's t = 0.
    """

    model: RobotModel
    config: ArmConfig
    drives: list[Drive]
    loop: SyncLoop | None
    supervisor: SafetySupervisor
    recorder: JointRecorder
    command_limits: CommandLimits
    velocity_limits: NDArray[np.float64]
    acceleration_limits: NDArray[np.float64]
    trajectory_start_ns: int | None

    # --- recording --------------------------------------------------------------------------
    def start_recording(self, path: str | Path, comment: str | None = None) -> None:
        """Record joint feedback (rad, rad/s, host ns timestamps of the SYNC) to a joint log,
        incrementally.

        Args:
            path: the joint-log CSV to write.
            comment: the header comment (default: model, nodes, SYNC period, timestamp meaning).

        Raises:
            OSError: the file cannot be created.
        """
        header = comment or (
            f"powerball arm recording: {self.model.name}, nodes {list(self.config.node_ids)}, "
            f"SYNC period {self.config.sync_period_s} s; timestamps = host time.time_ns() of the "
            "SYNC at which the drives sampled their positions"
        )
        self.recorder.start(path, header)
        if self.loop is not None:
            self.loop.overruns = self.loop.clamped_setpoints = 0

    def stop_recording(self) -> RecordingSummary | None:
        """Close the recording.

        Returns:
            Its summary (samples, largest feedback gap, overruns, clamped set-points, safety event),
            or None if none was running.
        """
        def finish(summary: RecordingSummary) -> None:
            summary.overruns = 0 if self.loop is None else self.loop.overruns
            summary.clamped_setpoints = 0 if self.loop is None else self.loop.clamped_setpoints
            summary.safety_event = self.supervisor.fault
            logger.info("recording: %s", summary)
        return self.recorder.stop(finish)

    # --- commanding -------------------------------------------------------------------------
    def positions(self) -> NDArray[np.float64]:
        """Newest actual positions from the TPDOs.

        Returns:
            (dof,) rad, ``NaN`` where no feedback arrived yet.
        """
        return np.array(
            [np.nan if d.feedback is None else d.feedback.position for d in self.drives]
        )

    def velocities(self) -> NDArray[np.float64]:
        """Newest actual velocities from the TPDOs.

        Returns:
            (dof,) rad/s (0 before the first).
        """
        return np.array([d.velocity for d in self.drives])

    @property
    def setpoint(self) -> NDArray[np.float64] | None:
        """The SYNC loop's current set-point (dof,), rad, or None before :meth:`enable`."""
        return None if self.loop is None else self.loop.setpoint

    def _require_enabled(self) -> SyncLoop:
        self.supervisor.raise_if_stopped()
        if not self.supervisor.expect_enabled or self.loop is None:
            raise CanError("the arm is not enabled: call enable() first")
        return self.loop

    def _current_setpoint(self) -> NDArray[np.float64]:
        setpoint = self._require_enabled().setpoint
        if setpoint is None:
            raise CanError("the SYNC loop has no set-point: call enable() first")
        return setpoint

    def clamp_velocities(self, velocities: ArrayLike) -> NDArray[np.float64]:
        """Clamp joint velocities to the model's limits, warning per clamped joint.

        Args:
            velocities: (dof,) rad/s.

        Returns:
            (dof,) the clamped velocities, rad/s.

        Raises:
            CanSettingError: not dof finite values.
        """
        return self.command_limits.clamp_velocities(velocities)

    def clamp_positions(self, positions: ArrayLike) -> NDArray[np.float64]:
        """Clamp joint positions to the model's limits, warning per clamped joint.

        Args:
            positions: (dof,) rad.

        Returns:
            (dof,) the clamped positions, rad.

        Raises:
            CanSettingError: not dof finite values.
        """
        return self.command_limits.clamp_positions(positions)

    def command_velocities(self, velocities: ArrayLike) -> None:
        """Joint velocity command, integrated into set-points every SYNC period until changed.

        Args:
            velocities: (dof,) rad/s, clamped to the limits (with a warning).

        Raises:
            CanError: the arm is not enabled.
            SafetyStopError: the arm is stopped.
            CanSettingError: not dof finite values.
        """
        loop = self._require_enabled()
        loop.set_source(VelocitySource(self.clamp_velocities(velocities)))

    def hold(self) -> None:
        """Stop commanding motion: the set-point decelerates (acceleration limit) and stays."""
        if self.loop is not None:
            self.loop.hold()

    def wait(self, seconds: float) -> None:
        """Sleep while watching for a safety stop.

        Args:
            seconds: how long, s.

        Raises:
            SafetyStopError: the arm was stopped meanwhile.
        """
        deadline = time.monotonic() + seconds
        while True:
            self.supervisor.raise_if_stopped()
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return
            time.sleep(min(remaining, 0.01))

    def _play(self, trajectory: Trajectory, settle_s: float) -> None:
        loop = self._require_enabled()
        with loop.lock:
            start = time.monotonic() + self.config.sync_period_s
            self.trajectory_start_ns = time.time_ns() + round((start - time.monotonic()) * 1e9)
            source = TrajectorySource(trajectory, start)
            loop.source = source
        # done once the trajectory's end was sampled and the limited set-point has come to rest
        # there: after a stalled cycle (a busy host) the set-point trails the trajectory and
        # catches up at the limits, so switching to hold at the trajectory's end would stop short
        while not source.done or not self._setpoint_at_rest(loop):
            self.wait(self.config.sync_period_s)
        with loop.lock:
            if loop.source is source:
                loop.source = HoldSource()
        self.wait(settle_s)

    @staticmethod
    def _setpoint_at_rest(loop: SyncLoop) -> bool:
        with loop.lock:
            state = loop.state
            return state is not None and bool(np.all(np.abs(state.velocity) <= 1e-9))

    def move_to(
        self, q_target: ArrayLike, velocity_scale: float = 0.5, settle_s: float = 0.0
    ) -> ProfileMove:
        """Direct position target: a bounded-jerk move from the current set-point, blocking.

        Args:
            q_target: (dof,) target, rad (clamped to the limits, with a warning).
            velocity_scale: fraction of the velocity and acceleration limits, in (0, 1].
            settle_s: rest after the move, s.

        Returns:
            The move played.

        Raises:
            CanError: the arm is not enabled.
            CanSettingError: a bad target or velocity scale.
            SafetyStopError: the arm was stopped during the move.
        """
        current = self._current_setpoint()
        if not 0.0 < velocity_scale <= 1.0:
            raise CanSettingError(f"velocity_scale must be in (0, 1], got {velocity_scale}")
        target = self.clamp_positions(q_target)
        move = ProfileMove(current, target, self.velocity_limits * velocity_scale,
                           acceleration_limits=self.acceleration_limits * velocity_scale)
        self._play(move, settle_s)
        return move

    def check_trajectory(self, trajectory: Trajectory) -> None:
        """Warn (per joint) if a trajectory leaves the position, velocity or acceleration limits.

        Args:
            trajectory: the trajectory (s, rad, rad/s).
        """
        self.command_limits.check_trajectory(trajectory)

    def run_trajectory(
        self,
        trajectory: Trajectory,
        record: str | Path | None = None,
        approach_velocity_scale: float = 0.5,
        settle_s: float = 0.1,
    ) -> RecordingSummary | None:
        """Play ``trajectory`` open loop in time (e.g. the calibration sequence), maybe recorded.

        First moves to the trajectory's start with a bounded-jerk move when the arm is not there.
        The recording is closed (and readable) even when the run is interrupted.

        Args:
            trajectory: the trajectory (s, rad, rad/s).
            record: joint-log CSV to record the run to, or None.
            approach_velocity_scale: velocity scale of the move to the start, in (0, 1].
            settle_s: rest after the approach and after the run, s.

        Returns:
            The recording summary (samples, largest feedback gap, trajectory start in host ns), or
            None without ``record``.

        Raises:
            CanError: the arm is not enabled.
            SafetyStopError: the arm was stopped during the run.
            OSError: ``record`` cannot be written.
        """
        current = self._current_setpoint()
        if record is not None:
            check_writable(record)
        self.check_trajectory(trajectory)
        start = self.clamp_positions(trajectory.sample(np.array([0.0]))[0][0])
        if np.max(np.abs(start - current)) > 1e-6:
            self.move_to(start, approach_velocity_scale, settle_s=settle_s)
        if record is not None:
            self.start_recording(record)
        try:
            self._play(trajectory, settle_s)
        finally:
            summary = self.stop_recording()
            if summary is not None:
                summary.trajectory_start_ns = self.trajectory_start_ns
        return summary
