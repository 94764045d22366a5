"""The six Powerball drives as one arm: start-up, SYNC loop, commanding, recording, safety.

Start-up (:meth:`Arm.open`): NMT reset communication, wait for every boot-up,
configure heartbeats (drives produce, 0x1017; drives consume ours, 0x1016),
SYNC and interpolation period, check the SYNC-loss timeout 0x200E is on, map
the PDOs (:mod:`.drive`), NMT start and check the heartbeats report
operational.

Control (:meth:`Arm.enable`): a control thread runs every SYNC period ``dt``:
it writes one row of feedback to the recording (positions the drives sampled at
the previous SYNC), computes the next set-point, sends it to the six drives
(RPDO2, interpolated position mode 7) and sends the SYNC. Set-point sources:

- velocity commands integrated each SYNC period (the thesis's approach,
  ipa_canopen): ``q_set(k+1) = q_set(k) + clamp(dq_cmd) * dt``;
- trajectories played open loop in time: ``q_set = q(t - t_start)``
  (:meth:`Arm.run_trajectory`, e.g. the calibration sequence), and direct
  position targets reached by a bounded-jerk move (eq. 5.1, :meth:`Arm.move_to`).

Every set-point is clamped to the model's joint limits and rate-limited to its
velocity limits (a warning names the joint when a command needed clamping).

Safety: a watchdog thread quick-stops every drive when any node's position
feedback is older than ``feedback_limit_s`` (default 0.1 s), a heartbeat is
missing or reports another NMT state, a drive reports fault, or an EMCY arrives
(reported by node and code). Any exception or KeyboardInterrupt inside
``with Arm(...) as arm:`` leaves every drive in quick stop or disabled.
"""

from __future__ import annotations

import logging
import math
import threading
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import canopen
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..measurement.recording import JointLogWriter
from ..model.robot_model import RobotModel
from ..motion.profiles import BoundedJerkProfile
from . import cia402
from .cia402 import DriveState
from .drive import Drive, DriveError, DriveFeedback
from .watchdog import (
    DEFAULT_FEEDBACK_LIMIT_S,
    FeedbackWatchdog,
    HeartbeatMonitor,
    SafetyEvent,
    SafetyStopError,
    describe_emcy,
)

logger = logging.getLogger(__name__)

NMT_OPERATIONAL = 5
NMT_STATE_NAMES = {0: "boot-up", 4: "stopped", 5: "operational", 127: "pre-operational"}


class CommandClampedWarning(UserWarning):
    """A command exceeded a joint position or velocity limit of the model and was clamped."""


@dataclass(frozen=True)
class ArmConfig:
    """Bus, node and timing settings (seconds, milliseconds where CANopen objects use them)."""

    interface: str = "socketcan"
    channel: str = "can0"
    bitrate: int = 500_000
    node_ids: tuple[int, ...] = (3, 4, 5, 6, 7, 8)
    master_node_id: int = 1
    sync_period_s: float = 0.01
    feedback_limit_s: float = DEFAULT_FEEDBACK_LIMIT_S
    producer_heartbeat_ms: int = 100
    heartbeat_timeout_s: float = 0.35
    master_heartbeat_ms: int = 100
    consumer_heartbeat_ms: int = 350
    sync_loss_timeout_ms: int | None = None
    boot_timeout_s: float = 3.0
    state_timeout_s: float = 0.5
    sdo_timeout_s: float = 0.3
    watchdog_period_s: float = 0.005

    def __post_init__(self) -> None:
        object.__setattr__(self, "node_ids", tuple(int(n) for n in self.node_ids))
        if len(set(self.node_ids)) != len(self.node_ids) or not all(1 <= n <= 127 for n in self.node_ids):
            raise ValueError(f"node ids must be distinct and in 1..127, got {self.node_ids}")
        if self.master_node_id in self.node_ids or not 1 <= self.master_node_id <= 127:
            raise ValueError(f"master node id {self.master_node_id} must be 1..127 and not a drive's id")
        if not 0.001 <= self.sync_period_s <= 0.255:
            raise ValueError(f"SYNC period must be 0.001..0.255 s, got {self.sync_period_s}")
        if not self.feedback_limit_s > self.sync_period_s:
            raise ValueError(f"feedback limit {self.feedback_limit_s} s must exceed the SYNC period")
        if self.sync_loss_timeout_ms is not None and self.sync_loss_timeout_ms <= 0:
            raise ValueError("the SYNC-loss timeout 0x200E must never be switched off (0)")
        if self.heartbeat_timeout_s * 1000 <= self.producer_heartbeat_ms:
            raise ValueError("heartbeat timeout must be longer than the drives' heartbeat period")
        if self.consumer_heartbeat_ms <= self.master_heartbeat_ms:
            raise ValueError("the drives' consumer heartbeat time must be longer than the master's heartbeat period")


@dataclass(frozen=True)
class NodeStatus:
    """One line of ``powerball arm status``."""

    node_id: int
    joint: str
    nmt_state: str
    drive_state: str
    position: float | None  # rad
    statusword: int | None

    def __str__(self) -> str:
        position = "-" if self.position is None else f"{math.degrees(self.position):9.3f} deg"
        word = "-" if self.statusword is None else f"0x{self.statusword:04X}"
        return f"node {self.node_id} ({self.joint}): NMT {self.nmt_state}, CiA 402 {self.drive_state}, " \
               f"statusword {word}, position {position}"


@dataclass
class RecordingSummary:
    """What a recording holds: samples and the largest gaps (seconds)."""

    path: Path | None
    samples: int = 0
    first_timestamp_ns: int | None = None
    last_timestamp_ns: int | None = None
    largest_sample_gap_s: float = 0.0
    largest_feedback_gap_s: dict[int, float] = field(default_factory=dict)
    incomplete_cycles: int = 0
    overruns: int = 0
    clamped_setpoints: int = 0
    start_monotonic: float | None = None
    trajectory_start_ns: int | None = None  # host wall time of t = 0 of the played trajectory
    safety_event: SafetyEvent | None = None

    @property
    def duration_s(self) -> float:
        if self.first_timestamp_ns is None or self.last_timestamp_ns is None:
            return 0.0
        return (self.last_timestamp_ns - self.first_timestamp_ns) * 1e-9

    def __str__(self) -> str:
        gaps = ", ".join(f"{node}: {gap * 1000:.0f} ms" for node, gap in sorted(self.largest_feedback_gap_s.items()))
        text = (f"{self.samples} samples over {self.duration_s:.2f} s"
                + (f" in {self.path}" if self.path else "")
                + f"; largest gap between samples {self.largest_sample_gap_s * 1000:.0f} ms; "
                f"largest feedback gap per node: {gaps or '-'}; "
                f"{self.incomplete_cycles} SYNC cycles without complete feedback, {self.overruns} control overruns, "
                f"{self.clamped_setpoints} clamped set-points")
        if self.safety_event is not None:
            text += f"; STOPPED: {self.safety_event.message}"
        return text


class Trajectory(Protocol):
    """What :meth:`Arm.run_trajectory` needs (e.g. :class:`powerball_pin.motion.sequences.JointTrajectory`)."""

    @property
    def duration(self) -> float: ...

    def sample(self, t: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...


class ProfileMove:
    """A synchronised bounded-jerk move ``q_start -> q_end`` (eq. 5.1, one time law for all joints)."""

    def __init__(self, q_start: ArrayLike, q_end: ArrayLike, velocity_limits: ArrayLike, min_duration: float = 0.05):
        self.q_start = np.asarray(q_start, dtype=float)
        self.q_end = np.asarray(q_end, dtype=float)
        delta = self.q_end - self.q_start
        durations = [min_duration] + [2.0 * abs(d) / v for d, v in zip(delta, np.asarray(velocity_limits, float),
                                                                                   strict=True)
                                      if d != 0.0]
        self._law = BoundedJerkProfile(1.0, max(durations))
        self._delta = delta

    @property
    def duration(self) -> float:
        return self._law.duration

    def sample(self, t: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        s, ds = self._law.position(t), self._law.velocity(t)
        return self.q_start + s[:, None] * self._delta, ds[:, None] * self._delta


class _Source:
    """Set-point source of the control loop."""

    done = False

    def setpoint(self, now: float, dt: float, previous: NDArray[np.float64]) -> NDArray[np.float64]:
        return previous


class _VelocitySource(_Source):
    def __init__(self, velocities: NDArray[np.float64]):
        self.velocities = velocities

    def setpoint(self, now: float, dt: float, previous: NDArray[np.float64]) -> NDArray[np.float64]:
        return previous + self.velocities * dt


class _TrajectorySource(_Source):
    def __init__(self, trajectory: Trajectory, start: float):
        self.trajectory = trajectory
        self.start = start
        self.duration = float(trajectory.duration)

    def setpoint(self, now: float, dt: float, previous: NDArray[np.float64]) -> NDArray[np.float64]:
        t = now - self.start
        if t >= self.duration:
            self.done = True
            t = self.duration
        return self.trajectory.sample(np.array([t]))[0][0]


class Arm:
    """Master of the six Powerball drives; use as a context manager (see module docstring)."""

    def __init__(self, model: RobotModel, config: ArmConfig | None = None):
        self.model = model
        self.config = config or ArmConfig()
        if len(self.config.node_ids) != model.dof:
            raise ValueError(f"{model.name} has {model.dof} joints but {len(self.config.node_ids)} node ids were given")
        self.lower, self.upper = (np.asarray(v, dtype=float) for v in model.joint_limits())
        self.velocity_limits = np.asarray(model.velocity_limits(), dtype=float)
        self.network: canopen.Network | None = None
        self.drives: list[Drive] = []
        self.feedback_watchdog = FeedbackWatchdog(self.config.node_ids, self.config.feedback_limit_s)
        self.heartbeats = HeartbeatMonitor(self.config.node_ids, self.config.heartbeat_timeout_s)
        self.events: list[SafetyEvent] = []
        self.emcy_log: list[tuple[int, int, int, float]] = []  # node, code, register, host monotonic time
        self._fault: SafetyEvent | None = None
        self._lock = threading.RLock()
        self._source: _Source = _Source()
        self._setpoint: NDArray[np.float64] | None = None
        self._expect_enabled = False
        self._control_thread: threading.Thread | None = None
        self._watchdog_thread: threading.Thread | None = None
        self._stop_threads = threading.Event()
        self._heartbeat_task = None
        self._last_sync: tuple[float, int] | None = None  # (monotonic, wall ns) of the newest SYNC
        self._writer: JointLogWriter | None = None
        self._record_lock = threading.Lock()  # the control thread writes rows, the caller opens / closes
        self._recording: RecordingSummary | None = None
        self._last_feedback_time: dict[int, float] = {}
        self.overruns = 0
        self.clamped_setpoints = 0
        self._warned_limits: set[tuple[int, str]] = set()
        self._loop_error: BaseException | None = None
        self._opened = False
        self.trajectory_start_ns: int | None = None

    # --- life cycle ---------------------------------------------------------------------
    def __enter__(self) -> Arm:
        try:
            return self.open()
        except BaseException:
            self.close(emergency=True)
            raise

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: object) -> None:
        if exc is not None and self._fault is None:
            kind = "interrupt" if isinstance(exc, KeyboardInterrupt) else "exception"
            self._trip(SafetyEvent(kind, f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__,
                                   time.monotonic()))
        self.close(emergency=exc is not None or self._fault is not None)

    def open(self) -> Arm:
        """Connect, NMT start-up with boot-up and heartbeat checks, configuration, PDO mapping."""
        config = self.config
        self.network = canopen.Network()
        self.network.NOTIFIER_CYCLE = 0.1  # receive timeout: bounds how long disconnect() waits
        self.network.connect(interface=config.interface, channel=config.channel, bitrate=config.bitrate)
        self._opened = True
        for node_id in config.node_ids:
            drive = Drive(self.network, node_id, config.sdo_timeout_s)
            drive.add_feedback_callback(self._on_feedback)
            drive.add_velocity_callback(lambda _drive: self._try_record())
            drive.node.emcy.add_callback(self._emcy_callback(node_id))
            self.network.subscribe(0x700 + node_id, self._heartbeat_callback(node_id))
            self.drives.append(drive)
        self._heartbeat_task = self.network.send_periodic(0x700 + config.master_node_id, [NMT_OPERATIONAL],
                                                          config.master_heartbeat_ms / 1000.0)
        self.heartbeats.clear_boot_ups()
        self.network.nmt.send_command(0x82)  # reset communication, all nodes
        missing = self.heartbeats.wait_for_boot_ups(config.boot_timeout_s)
        if missing:
            raise DriveError(f"no boot-up message from node(s) {missing} within {config.boot_timeout_s} s "
                             f"on {config.interface} {config.channel}")
        for drive in self.drives:
            drive.configure(config.producer_heartbeat_ms, config.master_node_id, config.consumer_heartbeat_ms,
                            config.sync_period_s, config.sync_loss_timeout_ms)
            drive.map_pdos()
        self.network.nmt.send_command(0x01)  # start, all nodes
        self._wait_for_nmt_operational()
        self.heartbeats.arm(time.monotonic(), NMT_OPERATIONAL)
        self._stop_threads.clear()
        self._watchdog_thread = threading.Thread(target=self._watchdog_loop, name="arm-watchdog", daemon=True)
        self._watchdog_thread.start()
        return self

    def _wait_for_nmt_operational(self) -> None:
        deadline = time.monotonic() + max(3 * self.config.producer_heartbeat_ms / 1000.0, 0.5)
        while True:
            waiting = [n for n in self.config.node_ids if self.heartbeats.state(n) != NMT_OPERATIONAL]
            if not waiting:
                return
            if time.monotonic() > deadline:
                states = {n: NMT_STATE_NAMES.get(self.heartbeats.state(n), str(self.heartbeats.state(n)))
                          for n in waiting}
                raise DriveError(f"node(s) not operational after NMT start (heartbeat states {states})")
            time.sleep(0.005)

    def close(self, emergency: bool = False) -> None:
        """Stop (quick stop if ``emergency``, else disable), stop threads and the recording, disconnect."""
        if not self._opened:
            return
        try:
            if self._expect_enabled or emergency:
                if emergency:
                    self._quick_stop_all(confirm=True)
                else:
                    try:
                        self.disable()
                    except (DriveError, SafetyStopError) as error:
                        logger.error("disable failed (%s): quick stop", error)
                        self._quick_stop_all(confirm=True)
            self._ensure_not_enabled()
        finally:
            self._stop_threads.set()
            for thread in (self._control_thread, self._watchdog_thread):
                if thread is not None and thread is not threading.current_thread():
                    thread.join(timeout=2.0)
            self._control_thread = self._watchdog_thread = None
            self.stop_recording()
            if self._heartbeat_task is not None:
                self._heartbeat_task.stop()
                self._heartbeat_task = None
            if self.network is not None:
                self.network.disconnect()
            self._opened = False

    def _ensure_not_enabled(self) -> None:
        """Read every statusword; quick-stop any drive still enabled (a last check before leaving)."""
        for drive in self.drives:
            try:
                state = drive.read_state()
            except DriveError as error:
                logger.error("cannot confirm node %d is stopped: %s", drive.node_id, error)
                continue
            if state is DriveState.OPERATION_ENABLED:
                logger.error("node %d still enabled at exit: quick stop", drive.node_id)
                try:
                    drive.write(0x6040, cia402.QUICK_STOP)
                except DriveError as error:
                    logger.error("%s", error)

    # --- bus callbacks --------------------------------------------------------------------
    def _heartbeat_callback(self, node_id: int):
        def on_heartbeat(can_id: int, data: bytearray, timestamp: float) -> None:
            if data:
                self.heartbeats.beat(node_id, data[0], time.monotonic())
        return on_heartbeat

    def _emcy_callback(self, node_id: int):
        def on_emcy(error: canopen.emcy.EmcyError) -> None:
            now = time.monotonic()
            self.emcy_log.append((node_id, error.code, error.register, now))
            if error.code & 0xFF00 == 0:
                return  # error reset
            self._trip(SafetyEvent("emcy", f"EMCY from node {node_id}: code 0x{error.code:04X} "
                                   f"({describe_emcy(error.code)}), error register 0x{error.register:02X}",
                                   now, node_id, error.code))
        return on_emcy

    def _on_feedback(self, drive: Drive, feedback: DriveFeedback) -> None:
        previous = self._last_feedback_time.get(drive.node_id)
        self._last_feedback_time[drive.node_id] = feedback.time_monotonic
        self.feedback_watchdog.feed(drive.node_id, feedback.time_monotonic)
        recording = self._recording
        if recording is not None and previous is not None and recording.start_monotonic is not None \
                and previous >= recording.start_monotonic:
            gap = feedback.time_monotonic - previous
            if gap > recording.largest_feedback_gap_s.get(drive.node_id, 0.0):
                recording.largest_feedback_gap_s[drive.node_id] = gap
        if self._expect_enabled:
            try:
                state = feedback.state
            except ValueError:
                state = None
            if state in (DriveState.FAULT, DriveState.FAULT_REACTION_ACTIVE):
                self._trip(SafetyEvent("drive fault", f"node {drive.node_id} reports '{state.value}' "
                                       f"(statusword 0x{feedback.statusword:04X})", feedback.time_monotonic,
                                       drive.node_id))
            elif state is not DriveState.OPERATION_ENABLED:
                self._trip(SafetyEvent("drive fault", f"node {drive.node_id} left operation enabled: "
                                       f"'{state.value if state else 'invalid'}' (statusword "
                                       f"0x{feedback.statusword:04X})", feedback.time_monotonic, drive.node_id))
        self._try_record()

    # --- safety -----------------------------------------------------------------------------
    @property
    def safety_event(self) -> SafetyEvent | None:
        """Why the arm was stopped, or ``None``."""
        return self._fault

    def _trip(self, event: SafetyEvent) -> None:
        """Quick stop on every drive (once per event) and remember why."""
        with self._lock:
            first = self._fault is None
            if first:
                self._fault = event
                self._expect_enabled = False
                self._source = _Source()
                self.events.append(event)
        if first:
            logger.error("quick stop on all drives: %s", event.message)
            self._quick_stop_all(confirm=False)
            self.feedback_watchdog.disarm()

    def _quick_stop_all(self, confirm: bool) -> None:
        for drive in self.drives:
            try:
                drive.quick_stop()
            except Exception as error:  # keep going: every other drive must still get its quick stop
                logger.error("node %d: quick stop PDO failed: %s", drive.node_id, error)
        if confirm:
            for drive in self.drives:
                try:
                    state = drive.read_state()
                    if state is DriveState.OPERATION_ENABLED:
                        drive.write(0x6040, cia402.QUICK_STOP)
                except DriveError as error:
                    logger.error("%s", error)
        with self._lock:
            self._expect_enabled = False

    def quick_stop(self, reason: str = "requested") -> None:
        """Quick stop on every drive now."""
        self._trip(SafetyEvent("exception", f"quick stop {reason}", time.monotonic()))

    def acknowledge_stop(self) -> SafetyEvent | None:
        """Clear a safety stop (after fixing its cause) so :meth:`enable` may run again."""
        with self._lock:
            event, self._fault = self._fault, None
        return event

    def _raise_if_stopped(self) -> None:
        if self._loop_error is not None:
            error, self._loop_error = self._loop_error, None
            raise RuntimeError(f"control loop failed: {error}") from error
        if self._fault is not None:
            raise SafetyStopError(self._fault)

    def _watchdog_loop(self) -> None:
        period = self.config.watchdog_period_s
        while not self._stop_threads.wait(period):
            now = time.monotonic()
            try:
                event = self.feedback_watchdog.check(now) or self.heartbeats.check(now)
            except Exception as error:  # a watchdog that cannot check must stop the arm, not die silently
                logger.exception("watchdog check failed")
                event = SafetyEvent("exception", f"watchdog check failed: {error!r}", now)
            if event is not None and self._fault is None:
                self._trip(event)

    # --- enabling ---------------------------------------------------------------------------
    def enable(self) -> None:
        """Start the SYNC loop holding the actual positions, then enable every drive (mode 7)."""
        self._raise_if_stopped()
        q = np.array([drive.read_position() for drive in self.drives])
        with self._lock:
            self._setpoint = q.copy()
            self._source = _Source()
        self._start_control_loop()
        self._wait_for_feedback(after=time.monotonic())
        try:
            for drive in self.drives:
                drive.enable(self.config.state_timeout_s, interpolation=True)
        except BaseException:
            self._quick_stop_all(confirm=False)
            raise
        with self._lock:
            self._expect_enabled = True
        self.feedback_watchdog.arm(time.monotonic())

    def disable(self) -> None:
        """Hold, then shutdown every drive (ready to switch on: disabled, brakes hold)."""
        with self._lock:
            self._source = _Source()
            self._expect_enabled = False
        self.feedback_watchdog.disarm()
        errors = []
        for drive in self.drives:
            try:
                drive.shutdown(self.config.state_timeout_s)
            except DriveError as error:
                errors.append(str(error))
        if errors:
            raise DriveError("; ".join(errors))

    def _wait_for_feedback(self, after: float, timeout_s: float | None = None) -> None:
        deadline = time.monotonic() + (timeout_s or 10 * self.config.sync_period_s + self.config.feedback_limit_s)
        while True:
            missing = [d.node_id for d in self.drives if d.feedback is None or d.feedback.time_monotonic < after]
            if not missing:
                return
            if time.monotonic() > deadline:
                self._trip(SafetyEvent("stale feedback", f"no position feedback from node(s) {missing} "
                                       "after the SYNC started", time.monotonic(), missing[0]))
                self._raise_if_stopped()
            time.sleep(0.002)

    # --- the control loop -------------------------------------------------------------------
    def _start_control_loop(self) -> None:
        if self._control_thread is not None and self._control_thread.is_alive():
            return
        self._control_thread = threading.Thread(target=self._control_loop, name="arm-sync", daemon=True)
        self._control_thread.start()

    def _control_loop(self) -> None:
        period = self.config.sync_period_s
        next_tick = time.monotonic()
        previous_tick = next_tick
        try:
            while not self._stop_threads.is_set():
                now = time.monotonic()
                if now < next_tick:
                    time.sleep(next_tick - now)
                    now = time.monotonic()
                self._record_cycle()
                dt = min(now - previous_tick, 3.0 * period) if now > previous_tick else period
                previous_tick = now
                with self._lock:
                    source = self._source
                    previous = self._setpoint
                    target = source.setpoint(now, dt, previous) if self._fault is None else previous
                    setpoint = self._limit(target, previous, dt)
                    self._setpoint = setpoint
                for drive, value in zip(self.drives, setpoint, strict=True):
                    drive.send_setpoint(float(value))
                self._last_sync = (time.monotonic(), time.time_ns())  # before sending: replies come at once
                self.network.sync.transmit()
                next_tick += period
                if next_tick < time.monotonic() - period:
                    self.overruns += 1
                    next_tick = time.monotonic() + period
        except Exception as error:  # a bus failure must not leave the drives enabled
            self._loop_error = error
            self._trip(SafetyEvent("exception", f"control loop failed: {error}", time.monotonic()))

    def _limit(self, target: NDArray[np.float64], previous: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
        """Clamp to the joint limits, rate-limit to the velocity limits (last line of defence)."""
        step = self.velocity_limits * dt * (1.0 + 1e-6) + 1e-9
        limited = np.clip(np.clip(target, previous - step, previous + step), self.lower, self.upper)
        if np.any(np.abs(limited - target) > 1e-9):
            self.clamped_setpoints += 1
            for joint in np.flatnonzero(np.abs(limited - target) > 1e-9):
                key = (int(joint), "loop")
                if key not in self._warned_limits:
                    self._warned_limits.add(key)
                    logger.warning("%s: set-point %.4f rad clamped to %.4f rad (model limits)",
                                   self.model.joints[joint].name, target[joint], limited[joint])
        return limited

    def _record_cycle(self) -> None:
        """Control thread, before the next SYNC: count the previous SYNC if its row is still incomplete."""
        with self._record_lock:
            recording, last_sync = self._recording, self._last_sync
            if recording is None or last_sync is None or recording.start_monotonic is None:
                return
            sync_monotonic, sync_ns = last_sync
            written = recording.last_timestamp_ns is not None and sync_ns <= recording.last_timestamp_ns
            if sync_monotonic >= recording.start_monotonic and not written:
                recording.incomplete_cycles += 1

    def _try_record(self) -> None:
        """Bus thread, on every TPDO: write the row of the newest SYNC once all drives answered it.

        One row = the positions and velocities every drive sampled at one SYNC,
        stamped with the host time the master sent that SYNC.
        """
        with self._record_lock:
            recording, last_sync, writer = self._recording, self._last_sync, self._writer
            if recording is None or last_sync is None or writer is None or recording.start_monotonic is None:
                return
            sync_monotonic, sync_ns = last_sync
            if sync_monotonic < recording.start_monotonic:
                return
            if recording.last_timestamp_ns is not None and sync_ns <= recording.last_timestamp_ns:
                return  # written already
            feedback = [drive.feedback for drive in self.drives]
            if any(f is None or f.time_monotonic < sync_monotonic for f in feedback):
                return
            if any(d.velocity_time_monotonic is None or d.velocity_time_monotonic < sync_monotonic
                   for d in self.drives):
                return
            self._write_row(recording, writer, sync_ns, feedback)

    def _write_row(self, recording: RecordingSummary, writer: JointLogWriter, sync_ns: int,
                   feedback: list[DriveFeedback]) -> None:
        q = np.array([f.position for f in feedback])
        dq = np.array([d.velocity for d in self.drives])
        writer.append(sync_ns, q, dq)
        if recording.last_timestamp_ns is not None:
            recording.largest_sample_gap_s = max(recording.largest_sample_gap_s,
                                                 (sync_ns - recording.last_timestamp_ns) * 1e-9)
        else:
            recording.first_timestamp_ns = sync_ns
        recording.last_timestamp_ns = sync_ns
        recording.samples += 1

    # --- recording --------------------------------------------------------------------------
    def start_recording(self, path: str | Path, comment: str | None = None) -> None:
        """Record joint feedback (rad, rad/s, host ns timestamps of the SYNC) to a joint log, incrementally."""
        self.stop_recording()
        header = comment or (f"powerball arm recording: {self.model.name}, nodes {list(self.config.node_ids)}, "
                             f"SYNC period {self.config.sync_period_s} s; timestamps = host time.time_ns() of the "
                             "SYNC at which the drives sampled their positions")
        writer = JointLogWriter(path, with_velocities=True, comment=header)
        with self._record_lock:
            self._writer = writer
            self._recording = RecordingSummary(Path(path), start_monotonic=time.monotonic())
            self.overruns = 0
            self.clamped_setpoints = 0

    def stop_recording(self) -> RecordingSummary | None:
        """Close the recording; returns its summary (``None`` if none was running)."""
        with self._record_lock:
            recording, writer = self._recording, self._writer
            self._recording = None
            self._writer = None
        if writer is not None:
            writer.close()
        if recording is not None:
            recording.overruns = self.overruns
            recording.clamped_setpoints = self.clamped_setpoints
            recording.safety_event = self._fault
            logger.info("recording: %s", recording)
        return recording

    # --- commanding -------------------------------------------------------------------------
    def positions(self) -> NDArray[np.float64]:
        """Newest actual positions (rad) from the TPDOs (``NaN`` where none arrived yet)."""
        return np.array([np.nan if d.feedback is None else d.feedback.position for d in self.drives])

    def velocities(self) -> NDArray[np.float64]:
        return np.array([d.velocity for d in self.drives])

    @property
    def setpoint(self) -> NDArray[np.float64] | None:
        return None if self._setpoint is None else self._setpoint.copy()

    def _require_enabled(self) -> None:
        self._raise_if_stopped()
        if not self._expect_enabled:
            raise RuntimeError("the arm is not enabled: call enable() first")

    def _warn(self, joint: int, text: str) -> None:
        warnings.warn(CommandClampedWarning(f"{self.model.joints[joint].name}: {text}"), stacklevel=3)

    def clamp_velocities(self, velocities: ArrayLike) -> NDArray[np.float64]:
        """Clamp joint velocities (rad/s) to the model's limits, warning per clamped joint."""
        dq = np.asarray(velocities, dtype=float).reshape(-1)
        if dq.shape != (self.model.dof,) or not np.all(np.isfinite(dq)):
            raise ValueError(f"velocity command needs {self.model.dof} finite values (rad/s), got {velocities}")
        clamped = np.clip(dq, -self.velocity_limits, self.velocity_limits)
        for joint in np.flatnonzero(clamped != dq):
            self._warn(joint, f"velocity command {dq[joint]:.4f} rad/s clamped to the limit "
                       f"{self.velocity_limits[joint]:.4f} rad/s")
        return clamped

    def clamp_positions(self, positions: ArrayLike) -> NDArray[np.float64]:
        """Clamp joint positions (rad) to the model's limits, warning per clamped joint."""
        q = np.asarray(positions, dtype=float).reshape(-1)
        if q.shape != (self.model.dof,) or not np.all(np.isfinite(q)):
            raise ValueError(f"position target needs {self.model.dof} finite values (rad), got {positions}")
        clamped = np.clip(q, self.lower, self.upper)
        for joint in np.flatnonzero(clamped != q):
            self._warn(joint, f"position target {q[joint]:.4f} rad clamped to the limit {clamped[joint]:.4f} rad")
        return clamped

    def command_velocities(self, velocities: ArrayLike) -> None:
        """Joint velocity command (rad/s), integrated into set-points every SYNC period until changed."""
        self._require_enabled()
        dq = self.clamp_velocities(velocities)
        with self._lock:
            self._source = _VelocitySource(dq)

    def hold(self) -> None:
        """Stop commanding motion: the set-point stays where it is."""
        with self._lock:
            self._source = _Source()

    def wait(self, seconds: float) -> None:
        """Sleep ``seconds`` while watching for a safety stop (raises :class:`SafetyStopError`)."""
        deadline = time.monotonic() + seconds
        while True:
            self._raise_if_stopped()
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return
            time.sleep(min(remaining, 0.01))

    def _play(self, trajectory: Trajectory, settle_s: float) -> None:
        with self._lock:
            start = time.monotonic() + self.config.sync_period_s
            self.trajectory_start_ns = time.time_ns() + round((start - time.monotonic()) * 1e9)
            source = _TrajectorySource(trajectory, start)
            self._source = source
        while not source.done:
            self.wait(self.config.sync_period_s)
        with self._lock:
            if self._source is source:
                self._source = _Source()
        self.wait(settle_s)

    def move_to(self, q_target: ArrayLike, velocity_scale: float = 0.5, settle_s: float = 0.0) -> ProfileMove:
        """Direct position target: a bounded-jerk move from the current set-point, blocking."""
        self._require_enabled()
        if not 0.0 < velocity_scale <= 1.0:
            raise ValueError(f"velocity_scale must be in (0, 1], got {velocity_scale}")
        target = self.clamp_positions(q_target)
        move = ProfileMove(self.setpoint, target, self.velocity_limits * velocity_scale)
        self._play(move, settle_s)
        return move

    def check_trajectory(self, trajectory: Trajectory) -> None:
        """Warn (per joint) if a trajectory leaves the position or velocity limits; the loop will clamp it."""
        t = np.arange(0.0, float(trajectory.duration) + self.config.sync_period_s, self.config.sync_period_s)
        q, dq = trajectory.sample(t)
        for joint in range(self.model.dof):
            low, high = q[:, joint].min(), q[:, joint].max()
            if low < self.lower[joint] or high > self.upper[joint]:
                self._warn(joint, f"trajectory spans [{low:.4f}, {high:.4f}] rad, outside the limits "
                           f"[{self.lower[joint]:.4f}, {self.upper[joint]:.4f}] rad: clamped")
            speed = np.abs(dq[:, joint]).max()
            if speed > self.velocity_limits[joint] * (1 + 1e-9):
                self._warn(joint, f"trajectory reaches {speed:.4f} rad/s, above the limit "
                           f"{self.velocity_limits[joint]:.4f} rad/s: rate-limited")

    def run_trajectory(self, trajectory: Trajectory, record: str | Path | None = None,
                       approach_velocity_scale: float = 0.5, settle_s: float = 0.1) -> RecordingSummary | None:
        """Play ``trajectory`` open loop in time (e.g. the calibration sequence), recording if asked.

        First moves to the trajectory's start with a bounded-jerk move when the arm is not there.
        Returns the recording summary (samples, largest feedback gap). The recording is
        closed (and readable) even when the run is interrupted.
        """
        self._require_enabled()
        self.check_trajectory(trajectory)
        start = self.clamp_positions(trajectory.sample(np.array([0.0]))[0][0])
        if np.max(np.abs(start - self.setpoint)) > 1e-6:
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

    # --- status -----------------------------------------------------------------------------
    def status(self) -> list[NodeStatus]:
        """NMT state (heartbeat), CiA 402 state, statusword and position of every node (SDO)."""
        lines = []
        for drive, joint in zip(self.drives, self.model.joints, strict=True):
            nmt = self.heartbeats.state(drive.node_id)
            try:
                word = drive.read(0x6041)
                state = cia402.state_from_statusword(word).value
                position = drive.read_position()
            except (DriveError, ValueError) as error:
                word, state, position = None, f"unknown ({error})", None
            lines.append(NodeStatus(drive.node_id, joint.name, NMT_STATE_NAMES.get(nmt, str(nmt)), state, position,
                                    word))
        return lines


def arm_states(arm: Arm) -> dict[int, DriveState]:
    """CiA 402 state of every node read over SDO (for checks after a stop)."""
    return {drive.node_id: drive.read_state() for drive in arm.drives}


def nodes_enabled(states: Sequence[DriveState]) -> list[int]:
    """Indices of the states that are operation enabled."""
    return [i for i, state in enumerate(states) if state is DriveState.OPERATION_ENABLED]
