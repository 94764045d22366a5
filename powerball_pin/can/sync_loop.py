"""The SYNC loop: every period ``dt`` one limited set-point to every drive, then the SYNC.

Per cycle (control thread): tell the recorder a new cycle starts, ask the
set-point source for the wished set-point, pass it through the
:class:`~.limits.SetpointLimiter` (position, velocity, acceleration), send it to
the six drives (RPDO2, interpolated position mode 7) and send the SYNC.
Set-point sources:

- :class:`HoldSource`: stay where the set-point is;
- :class:`VelocitySource`: velocity commands integrated each period,
  ``q_set(k+1) = q_set(k) + dq_cmd * dt`` (the thesis's approach, ipa_canopen);
- :class:`TrajectorySource`: a trajectory played open loop in time,
  ``q_set = q(t - t_start)`` (e.g. the calibration sequence or a
  :class:`ProfileMove`).

A failure inside the loop (e.g. bus-off) is handed to the safety supervisor,
which quick-stops the drives; the loop then ends.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Sequence
from typing import Protocol

import canopen
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..motion.profiles import BoundedJerkProfile, duration_for_acceleration_limit
from .drive import Drive
from .limits import TOLERANCE_RAD, LimiterState, SetpointLimiter
from .recorder import JointRecorder
from .supervisor import SafetySupervisor

logger = logging.getLogger(__name__)


class Trajectory(Protocol):
    """What the loop plays (e.g. :class:`powerball_pin.motion.trajectory.JointTrajectory`): rad,
    rad/s."""

    @property
    def duration(self) -> float:
        """Length of the trajectory, s."""

    def sample(self, t: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Positions and velocities at times ``t``.

        Args:
            t: (N,) times, s.

        Returns:
            ``(q, dq)``, each (N, dof): rad, rad/s.
        """


class ProfileMove:
    """A synchronised bounded-jerk move ``q_start -> q_end`` (eq. 5.1, one time law for all joints).

    The duration is the shortest that keeps every joint within ``velocity_limits`` (rad/s) and, if
    given, ``acceleration_limits`` (rad/s^2), and at least ``min_duration`` seconds.

    Args:
        q_start: (dof,) start, rad.
        q_end: (dof,) end, rad.
        velocity_limits: (dof,) or scalar, rad/s.
        min_duration: the shortest move, s.
        acceleration_limits: optional (dof,) or scalar, rad/s^2.
    """

    def __init__(
        self,
        q_start: ArrayLike,
        q_end: ArrayLike,
        velocity_limits: ArrayLike,
        min_duration: float = 0.05,
        acceleration_limits: ArrayLike | None = None,
    ):
        self.q_start = np.asarray(q_start, dtype=float)
        self.q_end = np.asarray(q_end, dtype=float)
        delta = self.q_end - self.q_start
        velocity = np.broadcast_to(np.asarray(velocity_limits, float), delta.shape)
        durations = [min_duration] + [
            2.0 * abs(d) / v for d, v in zip(delta, velocity, strict=True) if d != 0.0
        ]
        if acceleration_limits is not None:
            acceleration = np.broadcast_to(np.asarray(acceleration_limits, float), delta.shape)
            durations += [
                duration_for_acceleration_limit(d, a)
                for d, a in zip(delta, acceleration, strict=True)
                if d != 0.0
            ]
        self._law = BoundedJerkProfile(1.0, max(durations))
        self._delta = delta

    @property
    def duration(self) -> float:
        """The move's duration, s."""
        return self._law.duration

    def sample(self, t: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Positions and velocities along the move.

        Args:
            t: (N,) times since the start, s (held at the ends outside the move).

        Returns:
            ``(q, dq)``, each (N, dof): rad, rad/s.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        s, ds = self._law.position(t), self._law.velocity(t)
        return self.q_start + s[:, None] * self._delta, ds[:, None] * self._delta


class HoldSource:
    """Set-point source that keeps the previous set-point."""

    done = False

    def setpoint(self, now: float, dt: float, previous: NDArray[np.float64]) -> NDArray[np.float64]:
        """The wished set-point for the next SYNC period.

        Args:
            now: host ``time.monotonic()``, s.
            dt: the SYNC period, s.
            previous: (dof,) the previous set-point, rad.

        Returns:
            (dof,) rad: here ``previous`` (hold).
        """
        return previous

    def velocity(self, now: float) -> NDArray[np.float64] | None:
        """The wish's own velocity at ``now``, for the limiter's catch-up (step 2 of
        :mod:`.limits`), after :meth:`setpoint` was asked for ``now``.

        Args:
            now: host ``time.monotonic()``, s.

        Returns:
            (dof,) rad/s, or None when the source does not know it (the limiter then takes the
            wish's change per period): here None (a hold does not move).
        """
        return None


class VelocitySource(HoldSource):
    """Set-points that integrate a constant joint velocity.

    Args:
        velocities: (dof,) rad/s (already clamped to the limits).
    """
    def __init__(self, velocities: NDArray[np.float64]):
        self.velocities = velocities

    def setpoint(self, now: float, dt: float, previous: NDArray[np.float64]) -> NDArray[np.float64]:
        """``previous + velocities * dt``.

        Args:
            now: host ``time.monotonic()``, s (unused).
            dt: the SYNC period, s.
            previous: (dof,) the previous set-point, rad.

        Returns:
            (dof,) rad.
        """
        return previous + self.velocities * dt

    def velocity(self, now: float) -> NDArray[np.float64] | None:
        """The commanded velocities, rad/s.

        Args:
            now: host ``time.monotonic()``, s (unused).

        Returns:
            (dof,) rad/s.
        """
        return self.velocities


class TrajectorySource(HoldSource):
    """Set-points sampled from a trajectory in host time; ``done`` once its end is reached.

    Args:
        trajectory: the trajectory (s, rad).
        start: host ``time.monotonic()`` of its t = 0, s.
    """
    def __init__(self, trajectory: Trajectory, start: float):
        self.trajectory = trajectory
        self.start = start
        self.duration = float(trajectory.duration)
        self._velocity: NDArray[np.float64] | None = None

    def setpoint(self, now: float, dt: float, previous: NDArray[np.float64]) -> NDArray[np.float64]:
        """The trajectory at ``now - start`` (its end once past it, and ``done`` is set).

        Args:
            now: host ``time.monotonic()``, s.
            dt: the SYNC period, s (unused).
            previous: the previous set-point (unused).

        Returns:
            (dof,) rad.
        """
        t = now - self.start
        if t >= self.duration:
            self.done = True
            t = self.duration
        q, dq = self.trajectory.sample(np.array([t]))
        self._velocity = np.zeros_like(dq[0]) if self.done else dq[0]
        return q[0]

    def velocity(self, now: float) -> NDArray[np.float64] | None:
        """The trajectory's velocity at the instant last sampled (0 once its end is reached).

        Args:
            now: host ``time.monotonic()``, s (the instant :meth:`setpoint` sampled).

        Returns:
            (dof,) rad/s, or None before the first sample.
        """
        return self._velocity


class SyncLoop:
    """The control thread; state: the limiter state (set-point, velocity), the source, counters.

    Args:
        network: the connected network (SYNC is sent on it).
        drives: the drives, joint order.
        limiter: the per-SYNC set-point limiter.
        period_s: the SYNC period, s.
        recorder: told the time of every SYNC.
        supervisor: told when the loop fails.
        on_clamp: called ``(joint, wished rad, limited rad)`` when the limiter changes a
            set-point.
    """

    def __init__(
        self,
        network: canopen.Network,
        drives: Sequence[Drive],
        limiter: SetpointLimiter,
        period_s: float,
        recorder: JointRecorder,
        supervisor: SafetySupervisor,
        on_clamp: Callable[[int, float, float], None],
    ):
        self.network = network
        self.drives = list(drives)
        self.limiter = limiter
        self.period_s = period_s
        self.recorder = recorder
        self.supervisor = supervisor
        self.on_clamp = (
            on_clamp  # (joint index, wished rad, limited rad), once per clamped cycle and joint
        )
        self.lock = threading.Lock()
        self.source: HoldSource = HoldSource()
        self.state: LimiterState | None = None
        self.overruns = 0
        self.clamped_setpoints = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def setpoint(self) -> NDArray[np.float64] | None:
        """A copy of the current set-point (dof,), rad, or None before :meth:`hold_at`."""
        state = self.state
        return None if state is None else state.setpoint.copy()

    def hold_at(self, q: ArrayLike) -> None:
        """Set-point ``q`` at rest, hold source (before enabling).

        Args:
            q: (dof,) joint angles, rad.
        """
        with self.lock:
            self.state = LimiterState.at_rest(q)
            self.source = HoldSource()

    def set_source(self, source: HoldSource) -> None:
        """Replace the set-point source (takes effect at the next SYNC period).

        Args:
            source: the new source.
        """
        with self.lock:
            self.source = source

    def hold(self) -> None:
        """Hold: the set-point decelerates within the limits and stays."""
        self.set_source(HoldSource())

    def start(self) -> None:
        """Start the control thread (no-op when it runs)."""
        if self._thread is not None and self._thread.is_alive():
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="arm-sync", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the control thread (waits up to 2 s; safe from the thread itself)."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        self._thread = None

    def _run(self) -> None:
        period = self.period_s
        next_tick = time.monotonic()
        previous_tick = next_tick
        try:
            while not self._stop.is_set():
                now = time.monotonic()
                if now < next_tick:
                    time.sleep(next_tick - now)
                    now = time.monotonic()
                self.recorder.cycle()
                dt = min(now - previous_tick, 3.0 * period) if now > previous_tick else period
                previous_tick = now
                setpoint = self._next_setpoint(now, dt)
                for drive, value in zip(self.drives, setpoint, strict=True):
                    drive.send_setpoint(float(value))
                self.recorder.sync_sent(
                    time.monotonic(), time.time_ns()
                )  # before sending: replies come at once
                self.network.sync.transmit()
                next_tick += period
                if next_tick < time.monotonic() - period:
                    self.overruns += 1
                    next_tick = time.monotonic() + period
        except Exception as error:  # a bus failure must not leave the drives enabled
            self.supervisor.loop_failed(error)

    def _next_setpoint(self, now: float, dt: float) -> NDArray[np.float64]:
        """The limited set-point for this cycle; ``dt`` (measured, capped) advances the sources
        only."""
        with self.lock:
            state = self.state
            if state is None:
                raise RuntimeError("SYNC loop started without a set-point")
            if self.supervisor.fault is not None:
                wish, wish_velocity = state.setpoint, None
            else:
                wish = self.source.setpoint(now, dt, state.setpoint)
                wish_velocity = self.source.velocity(now)
            # the drives interpolate each set-point over the configured period (0x60C2), whatever
            # the host's timing: a step is limited per period, so a late cycle cannot command a
            # faster move; the source's own velocity keeps the catch-up after a late cycle from
            # overshooting a wish that has stopped meanwhile
            new = self.limiter.limit(np.asarray(wish, dtype=float), state, self.period_s,
                                     wish_velocity)
            self.state = new
        deviation = np.abs(new.setpoint - wish)
        if np.any(deviation > TOLERANCE_RAD):
            self.clamped_setpoints += 1
            for joint in np.flatnonzero(deviation > TOLERANCE_RAD):
                self.on_clamp(int(joint), float(wish[joint]), float(new.setpoint[joint]))
        return new.setpoint
