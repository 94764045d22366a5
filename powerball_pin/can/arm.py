"""The six Powerball drives as one arm: start-up, enabling, commanding, status.

:class:`Arm` composes three small parts, each with its state passed in explicitly:

- :class:`~.sync_loop.SyncLoop` (control thread): every SYNC period ``dt`` the
  next set-point from the current source, limited, to the six drives, then the SYNC;
- :class:`~.supervisor.SafetySupervisor` (watchdog thread and bus callbacks):
  feedback and heartbeat watchdogs, drive faults, EMCYs, the quick stop;
- :class:`~.recorder.JointRecorder` (bus thread): one row per SYNC to the joint log.

Velocity commands, moves, trajectories and recordings are the base class
:class:`~.arm_motion.ArmMotion`; this module keeps the life cycle, the safety state and
enabling.

Start-up (:meth:`Arm.open`): NMT reset communication, wait for every boot-up,
configure heartbeats (drives produce, 0x1017; drives consume ours, 0x1016),
SYNC and interpolation period, check the SYNC-loss timeout 0x200E is on, map
the PDOs (:mod:`.drive`), NMT start and check the heartbeats report
operational.

Limits: every set-point obeys the model's position and velocity limits and the
acceleration limit ``v_max / acceleration_time_s`` together (:mod:`.limits`).
An arm whose actual position is outside the model's limits refuses to
:meth:`~Arm.enable` with a message naming the joint; ``enable(recover=True)``
enables it and moves it back inside with a slow bounded-jerk move instead.

Safety: the supervisor quick-stops every drive when any node's position
feedback is older than ``feedback_limit_s`` (default 0.1 s), a heartbeat is
missing or reports another NMT state, a drive reports fault, an EMCY arrives or
the SYNC loop fails (e.g. bus-off). Any exception or KeyboardInterrupt inside
``with Arm(...) as arm:`` leaves every drive in quick stop or disabled, and
:meth:`Arm.close` cannot be interrupted half-way (signals are held until it is done).
"""

from __future__ import annotations

import logging
import time

import canopen
import numpy as np
from numpy.typing import ArrayLike

from ..errors import CanError, CanSettingError
from ..model.robot_model import RobotModel
from ..signals import deferred_interrupts
from .arm_motion import ArmMotion
from .bus_threads import quiet_library_threads
from .cia402 import DriveState
from .command_limits import CommandClampedWarning, CommandLimits
from .config import ArmConfig, NodeStatus
from .drive import Drive, DriveError
from .limits import OutOfLimitsError, SetpointLimiter
from .protocol import COB_EMCY, COB_HEARTBEAT, NMT_OPERATIONAL
from .recorder import JointRecorder, RecordingSummary
from .startup import start_up_nodes
from .status import node_statuses, nodes_enabled
from .supervisor import SafetySupervisor
from .sync_loop import ProfileMove, SyncLoop, Trajectory
from .watchdog import FeedbackWatchdog, HeartbeatMonitor, SafetyEvent, SafetyStopError

logger = logging.getLogger(__name__)

__all__ = [
    "Arm",
    "ArmConfig",
    "CommandClampedWarning",
    "NodeStatus",
    "OutOfLimitsError",
    "ProfileMove",
    "RecordingSummary",
    "Trajectory",
    "arm_states",
    "nodes_enabled",
]

RECOVERY_VELOCITY_SCALE = 0.25
"""``enable(recover=True)`` moves an out-of-limit joint back at this fraction of its velocity limit.
"""


class Arm(ArmMotion):
    """Master of the six Powerball drives; use as a context manager (see the module docstring).

    Args:
        model: the robot (joint names and position / velocity limits, rad and rad/s).
        config: bus, node ids, periods and timeouts (default :class:`ArmConfig`).

    Raises:
        CanSettingError: the config's node ids do not match the model's joints.
    """

    def __init__(self, model: RobotModel, config: ArmConfig | None = None):
        self.model = model
        self.config = config or ArmConfig()
        if len(self.config.node_ids) != model.dof:
            raise CanSettingError(
                f"{model.name} has {model.dof} joints but {len(self.config.node_ids)} node ids "
                "were given"
            )
        self.lower, self.upper = (np.asarray(v, dtype=float) for v in model.joint_limits())
        self.velocity_limits = np.asarray(model.velocity_limits(), dtype=float)
        self.acceleration_limits = self.velocity_limits / self.config.acceleration_time_s
        self.limiter = SetpointLimiter(
            self.lower, self.upper, self.velocity_limits, self.acceleration_limits
        )
        self.command_limits = CommandLimits(
            model.joint_names, self.lower, self.upper, self.velocity_limits,
            self.acceleration_limits, self.config.sync_period_s,
        )
        self.network: canopen.Network | None = None
        self.drives: list[Drive] = []
        self.feedback_watchdog = FeedbackWatchdog(
            self.config.node_ids, self.config.feedback_limit_s
        )
        self.heartbeats = HeartbeatMonitor(self.config.node_ids, self.config.heartbeat_timeout_s)
        self.supervisor = SafetySupervisor(
            self.drives,
            self.feedback_watchdog,
            self.heartbeats,
            self.config.watchdog_period_s,
            on_trip=self._hold_quietly,
        )
        self.recorder = JointRecorder(self.drives)
        self.loop: SyncLoop | None = None
        self._heartbeat_task: canopen.network.PeriodicMessageTask | None = None
        self._warned_limits: set[int] = set()
        self._opened = False
        self.trajectory_start_ns: int | None = None

    # --- life cycle ---------------------------------------------------------------------
    def __enter__(self) -> Arm:
        try:
            return self.open()
        except BaseException:
            self.close(emergency=True)
            raise

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: object
    ) -> None:
        with deferred_interrupts(deliver=exc is None):
            if exc is not None and self.supervisor.fault is None:
                kind = "interrupt" if isinstance(exc, KeyboardInterrupt) else "exception"
                self.supervisor.trip(SafetyEvent(kind, f"{type(exc).__name__}: {exc}" if str(exc)
                                                 else type(exc).__name__, time.monotonic()))
            self.close(emergency=exc is not None or self.supervisor.fault is not None)

    def open(self) -> Arm:
        """Connect, NMT start-up with boot-up and heartbeat checks, configuration, PDO mapping.

        Returns:
            The arm (so ``Arm(...).open()`` chains); the supervisor is watching.

        Raises:
            DriveError: a node that does not boot, answer an SDO or become operational.
            CanSettingError: a configuration value a drive cannot take.
            can.CanError: python-can cannot open the interface or channel.
        """
        config = self.config
        quiet_library_threads()  # python-can's threads end on a bus fault with one log line
        self.network = canopen.Network()
        self.network.NOTIFIER_CYCLE = 0.1  # receive timeout: bounds how long disconnect() waits
        self.network.connect(
            interface=config.interface, channel=config.channel, bitrate=config.bitrate
        )
        self._opened = True
        for node_id in config.node_ids:
            drive = Drive(self.network, node_id, config.sdo_timeout_s)
            drive.add_feedback_callback(self._on_feedback)
            drive.add_velocity_callback(lambda _drive: self.recorder.offer())
            drive.node.emcy.add_callback(self.supervisor.emcy_callback(node_id))
            # before canopen's EMCY parser, which drops a short frame with a log line
            self.network.subscribers.setdefault(COB_EMCY + node_id, []).insert(
                0, self.supervisor.emcy_frame_callback(node_id)
            )
            self.network.subscribe(
                COB_HEARTBEAT + node_id, self.supervisor.heartbeat_callback(node_id)
            )
            self.drives.append(drive)
        self.supervisor.drives = self.recorder.drives = self.drives
        self.loop = SyncLoop(
            self.network,
            self.drives,
            self.limiter,
            config.sync_period_s,
            self.recorder,
            self.supervisor,
            self._on_clamp,
        )
        self._heartbeat_task = self.network.send_periodic(
            COB_HEARTBEAT + config.master_node_id,
            bytes([NMT_OPERATIONAL]),
            config.master_heartbeat_ms / 1000.0,
        )
        start_up_nodes(self.network, self.drives, self.heartbeats, config)
        self.supervisor.start()
        return self

    def close(self, emergency: bool = False) -> None:
        """Stop (quick stop if ``emergency``, else disable), stop threads and the recording,
        disconnect.

        Runs to the end even if interrupted: SIGINT, SIGTERM and SIGHUP are held until it is done,
        and a failing step (e.g. a bus-off while disconnecting) is logged, not raised over the
        cause.

        Args:
            emergency: quick-stop every drive instead of a controlled disable.
        """
        if not self._opened:
            return
        with deferred_interrupts(deliver=not emergency):
            try:
                if self.supervisor.expect_enabled or emergency:
                    if emergency:
                        self.supervisor.quick_stop_all(confirm=True)
                    else:
                        try:
                            self.disable()
                        except (DriveError, SafetyStopError) as error:
                            logger.error("disable failed (%s): quick stop", error)
                            self.supervisor.quick_stop_all(confirm=True)
                self.supervisor.ensure_not_enabled()
            finally:
                self._release()

    def _release(self) -> None:
        """Threads, recording, heartbeat, bus: each step runs even if an earlier one failed."""
        steps = [
            ("stop the SYNC loop", self.loop.stop if self.loop is not None else None),
            ("stop the watchdog", self.supervisor.stop),
            ("close the recording", self.stop_recording),
            (
                "stop the master heartbeat",
                self._heartbeat_task.stop if self._heartbeat_task else None,
            ),
            ("disconnect", self.network.disconnect if self.network is not None else None),
        ]
        for what, step in steps:
            if step is None:
                continue
            try:
                step()
            except Exception as error:
                logger.error("could not %s: %s", what, error)
        self._heartbeat_task = None
        self._opened = False

    # --- bus callbacks --------------------------------------------------------------------
    def _on_feedback(self, drive: Drive, feedback) -> None:
        self.recorder.feedback(drive, feedback)
        self.supervisor.feedback(drive, feedback)
        self.recorder.offer()

    def _hold_quietly(self) -> None:
        if self.loop is not None:
            self.loop.hold()

    def _on_clamp(self, joint: int, wish: float, limited: float) -> None:
        if joint not in self._warned_limits:
            self._warned_limits.add(joint)
            logger.warning(
                "%s: set-point %.4f rad limited to %.4f rad (model position / velocity / "
                "acceleration limits)",
                self.model.joints[joint].name,
                wish,
                limited,
            )

    # --- safety -----------------------------------------------------------------------------
    @property
    def safety_event(self) -> SafetyEvent | None:
        """Why the arm was stopped, or ``None``."""
        return self.supervisor.fault

    @property
    def events(self) -> list[SafetyEvent]:
        """Every safety event so far, oldest first."""
        return self.supervisor.events

    @property
    def emcy_log(self) -> list[tuple[int, int, int, float]]:
        """EMCYs received: (node id, error code, error register, host monotonic s)."""
        return self.supervisor.emcy_log

    @property
    def overruns(self) -> int:
        """SYNC periods the control thread missed (since open or the last recording start)."""
        return 0 if self.loop is None else self.loop.overruns

    @property
    def clamped_setpoints(self) -> int:
        """Set-points the limiter changed (since open or the last recording start)."""
        return 0 if self.loop is None else self.loop.clamped_setpoints

    def quick_stop(self, reason: str = "requested") -> None:
        """Quick stop on every drive now (the arm then refuses commands until
        :meth:`acknowledge_stop`).

        Args:
            reason: text for the safety event.
        """
        self.supervisor.trip(SafetyEvent("exception", f"quick stop {reason}", time.monotonic()))

    def acknowledge_stop(self) -> SafetyEvent | None:
        """Clear a safety stop (after fixing its cause) so :meth:`enable` may run again.

        Returns:
            The event that was cleared, or None if there was none.
        """
        return self.supervisor.acknowledge()

    # --- enabling ---------------------------------------------------------------------------
    def check_within_limits(self, q: ArrayLike | None = None) -> None:
        """Refuse a configuration outside the model's position limits.

        Args:
            q: (dof,) joint angles, rad (default: the actual positions read over SDO).

        Raises:
            OutOfLimitsError: naming every joint outside, with value and range.
            DriveError: an SDO read failed.
        """
        if q is None:
            q = np.array([drive.read_position() for drive in self.drives])
        problems = self.limiter.violations(q, self.model.joint_names)
        if problems:
            raise OutOfLimitsError(
                f"{self.model.name}: refusing to enable: "
                + "; ".join(problems)
                + " (move the joint inside by hand, or enable with recovery to move it back "
                f"at {RECOVERY_VELOCITY_SCALE:.0%} of its velocity limit)"
            )

    def enable(self, recover: bool = False) -> None:
        """Start the SYNC loop holding the actual positions, then enable every drive (mode 7).

        Refuses (before any drive is enabled) if a joint is outside the model's position limits;
        with ``recover`` it enables and moves such joints back to the nearest limit at
        :data:`RECOVERY_VELOCITY_SCALE` of their velocity limits instead.

        Args:
            recover: enable out-of-limit joints and move them back inside.

        Raises:
            OutOfLimitsError: a joint outside its limits (without ``recover``).
            SafetyStopError: the arm is stopped, or no feedback arrives after the SYNC starts.
            CanError: the arm is not open.
            DriveError: a drive does not reach operation enabled (all are quick-stopped).
        """
        self.supervisor.raise_if_stopped()
        if self.loop is None:
            raise CanError("the arm is not open: use it as a context manager or call open() first")
        q = np.array([drive.read_position() for drive in self.drives])
        if not recover:
            self.check_within_limits(q)
        self.loop.hold_at(q)
        self.loop.start()
        self._wait_for_feedback(after=time.monotonic())
        try:
            for drive in self.drives:
                drive.enable(self.config.state_timeout_s, interpolation=True)
        except BaseException:
            self.supervisor.quick_stop_all(confirm=False)
            raise
        self.supervisor.mark_enabled()
        inside = np.clip(q, self.lower, self.upper)
        if recover and np.any(inside != q):
            logger.warning("moving back inside the limits: " + "; ".join(self.limiter.violations(
                q, self.model.joint_names)))
            self.move_to(inside, RECOVERY_VELOCITY_SCALE)

    def disable(self) -> None:
        """Hold, then shutdown every drive (ready to switch on: disabled, brakes hold)."""
        if self.loop is not None:
            self.loop.hold()
        self.supervisor.mark_disabled()
        errors = []
        for drive in self.drives:
            try:
                drive.shutdown()
            except DriveError as error:
                errors.append(str(error))
        if errors:
            raise DriveError("; ".join(errors))

    def _wait_for_feedback(self, after: float, timeout_s: float | None = None) -> None:
        deadline = time.monotonic() + (
            timeout_s or 10 * self.config.sync_period_s + self.config.feedback_limit_s
        )
        while True:
            missing = [
                d.node_id
                for d in self.drives
                if d.feedback is None or d.feedback.time_monotonic < after
            ]
            if not missing:
                return
            if time.monotonic() > deadline:
                self.supervisor.trip(
                    SafetyEvent(
                        "stale feedback",
                        f"no position feedback from node(s) {missing} after the SYNC started",
                        time.monotonic(),
                        missing[0],
                    )
                )
                self.supervisor.raise_if_stopped()
            time.sleep(0.002)

    # --- status -----------------------------------------------------------------------------
    def status(self) -> list[NodeStatus]:
        """NMT state (heartbeat), CiA 402 state, statusword and position of every node (SDO).

        Returns:
            One :class:`NodeStatus` per node ("unknown" where a node does not answer).
        """
        return node_statuses(self.drives, self.model.joints, self.heartbeats)


def arm_states(arm: Arm) -> dict[int, DriveState]:
    """CiA 402 state of every node read over SDO (for checks after a stop).

    Args:
        arm: an open arm.

    Returns:
        Node id -> drive state.

    Raises:
        DriveError: an SDO read failed.
    """
    return {drive.node_id: drive.read_state() for drive in arm.drives}
