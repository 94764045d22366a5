"""The arm's safety supervisor: watchdogs, fault detection and the quick stop.

One :class:`SafetySupervisor` per arm. The bus thread feeds it (heartbeats,
EMCYs, TPDO feedback); its own thread checks the feedback and heartbeat
watchdogs every ``period_s``. Any :class:`~.watchdog.SafetyEvent` (stale
feedback, lost heartbeat, wrong NMT state, drive fault, EMCY, an exception or
interrupt in the caller, a failed SYNC loop) trips it once: it stops commanding
motion (``on_trip``), sends a quick stop to every drive and remembers why, so
the caller's next call raises :class:`~.watchdog.SafetyStopError`.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Sequence

import canopen

from ..errors import CanError
from . import cia402
from . import object_dictionary as odx
from .cia402 import DriveState
from .drive import Drive, DriveFeedback
from .protocol import EMCY_ERROR_RESET_MASK, EMCY_LENGTH
from .watchdog import (
    FeedbackWatchdog,
    HeartbeatMonitor,
    SafetyEvent,
    SafetyStopError,
    describe_emcy,
)

logger = logging.getLogger(__name__)


class SafetySupervisor:
    """Fault state of the arm and the quick stop (state: ``fault``, ``events``, ``expect_enabled``).

    Args:
        drives: the drives to quick-stop (may be filled in after construction).
        feedback_watchdog: the position-feedback watchdog.
        heartbeats: the heartbeat monitor.
        period_s: how often the watchdog thread checks both, s.
        on_trip: called once per trip, before the quick stop (stops commanding motion).
    """

    def __init__(
        self,
        drives: Sequence[Drive],
        feedback_watchdog: FeedbackWatchdog,
        heartbeats: HeartbeatMonitor,
        period_s: float,
        on_trip: Callable[[], None],
    ):
        self.drives = list(drives)
        self.feedback_watchdog = feedback_watchdog
        self.heartbeats = heartbeats
        self.period_s = period_s
        self.on_trip = on_trip
        self.events: list[SafetyEvent] = []
        self.emcy_log: list[
            tuple[int, int, int, float]
        ] = []  # node, code, register, host monotonic time
        self.fault: SafetyEvent | None = None
        self.expect_enabled = False
        self.loop_error: BaseException | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # --- thread -----------------------------------------------------------------------------
    def start(self) -> None:
        """Start the watchdog thread."""
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="arm-watchdog", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the watchdog thread (waits up to 2 s; safe from the thread itself)."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        self._thread = None

    def _run(self) -> None:
        while not self._stop.wait(self.period_s):
            now = time.monotonic()
            try:
                event = self.feedback_watchdog.check(now) or self.heartbeats.check(now)
            except (
                Exception
            ) as error:  # a watchdog that cannot check must stop the arm, not die silently
                logger.exception("watchdog check failed")
                event = SafetyEvent("exception", f"watchdog check failed: {error!r}", now)
            if event is not None and self.fault is None:
                self.trip(event)

    # --- enabled / disabled -----------------------------------------------------------------
    def mark_enabled(self) -> None:
        """The drives are enabled: arm the feedback watchdog from now."""
        with self._lock:
            self.expect_enabled = True
        self.feedback_watchdog.arm(time.monotonic())

    def mark_disabled(self) -> None:
        """The drives are disabled: disarm the feedback watchdog."""
        with self._lock:
            self.expect_enabled = False
        self.feedback_watchdog.disarm()

    # --- bus callbacks (bus thread) ---------------------------------------------------------
    def heartbeat_callback(self, node_id: int) -> Callable[[int, bytearray, float], None]:
        """The bus callback for node ``node_id``'s heartbeat COB-ID.

        Args:
            node_id: the node.

        Returns:
            A callback ``(can_id, data, timestamp)`` that feeds the heartbeat monitor.
        """
        def on_heartbeat(can_id: int, data: bytearray, timestamp: float) -> None:
            if data:
                self.heartbeats.beat(node_id, data[0], time.monotonic())
        return on_heartbeat

    def emcy_callback(self, node_id: int) -> Callable[[canopen.emcy.EmcyError], None]:
        """The EMCY callback of node ``node_id``: log every EMCY, trip on any but error reset.

        Args:
            node_id: the node.

        Returns:
            A callback taking canopen's ``EmcyError``.
        """
        def on_emcy(error: canopen.emcy.EmcyError) -> None:
            now = time.monotonic()
            self.emcy_log.append((node_id, error.code, error.register, now))
            if error.code & EMCY_ERROR_RESET_MASK == 0:
                return  # error reset
            self.trip(
                SafetyEvent(
                    "emcy",
                    f"EMCY from node {node_id}: code 0x{error.code:04X} "
                    f"({describe_emcy(error.code)}), error register 0x{error.register:02X}",
                    now,
                    node_id,
                    error.code,
                )
            )

        return on_emcy

    def emcy_frame_callback(self, node_id: int) -> Callable[[int, bytearray, float], None]:
        """A raw subscriber of node ``node_id``'s EMCY COB-ID: trip on a frame shorter than the
        8 bytes of CiA 301 (canopen's parser cannot unpack it and dropped it: a 1-byte EMCY was
        ignored, exit 0).

        Args:
            node_id: the node.

        Returns:
            A canopen subscriber ``(can_id, data, timestamp)``.
        """
        def on_frame(can_id: int, data: bytearray, timestamp: float) -> None:
            if len(data) < EMCY_LENGTH:
                self.trip(
                    SafetyEvent(
                        "emcy",
                        f"EMCY from node {node_id} with {len(data)} bytes (CiA 301 sends "
                        f"{EMCY_LENGTH}): a damaged frame, treated as a fault",
                        time.monotonic(),
                        node_id,
                    )
                )

        return on_frame

    def feedback(self, drive: Drive, feedback: DriveFeedback) -> None:
        """Every TPDO1: feed the watchdog; while enabled, trip on any state but operation enabled.

        Args:
            drive: the drive that sent it.
            feedback: its feedback (statusword, host receive time).
        """
        self.feedback_watchdog.feed(drive.node_id, feedback.time_monotonic)
        if not self.expect_enabled:
            return
        try:
            state: DriveState | None = feedback.state
        except ValueError:
            state = None
        if state in (DriveState.FAULT, DriveState.FAULT_REACTION_ACTIVE):
            self.trip(
                SafetyEvent(
                    "drive fault",
                    f"node {drive.node_id} reports '{state.value}' "
                    f"(statusword 0x{feedback.statusword:04X})",
                    feedback.time_monotonic,
                    drive.node_id,
                )
            )
        elif state is not DriveState.OPERATION_ENABLED:
            self.trip(
                SafetyEvent(
                    "drive fault",
                    f"node {drive.node_id} left operation enabled: "
                    f"'{state.value if state else 'invalid'}' (statusword "
                    f"0x{feedback.statusword:04X})",
                    feedback.time_monotonic,
                    drive.node_id,
                )
            )

    # --- the quick stop ---------------------------------------------------------------------
    def trip(self, event: SafetyEvent) -> None:
        """Quick stop on every drive (once per event) and remember why.

        Args:
            event: why; only the first event of a stop is acted on.
        """
        with self._lock:
            first = self.fault is None
            if first:
                self.fault = event
                self.expect_enabled = False
                self.events.append(event)
        if first:
            self.on_trip()
            logger.error("quick stop on all drives: %s", event.message)
            self.quick_stop_all(confirm=False)
            self.feedback_watchdog.disarm()

    def loop_failed(self, error: BaseException) -> None:
        """The SYNC loop died (e.g. bus-off): remember the error and trip.

        Args:
            error: what the loop raised.
        """
        self.loop_error = error
        self.trip(SafetyEvent("exception", f"control loop failed: {error}", time.monotonic()))

    def quick_stop_all(self, confirm: bool) -> None:
        """Quick stop PDO to every drive, each attempted even if another fails.

        Args:
            confirm: also check each drive over SDO and send the quick stop again by SDO where one
                is still enabled (failures are logged in one error line).
        """
        failures = []
        for drive in self.drives:
            try:
                drive.quick_stop()
            except (
                Exception
            ) as error:  # keep going: every other drive must still get its quick stop
                failures.append(f"node {drive.node_id}: {error}")
        if confirm:
            for drive in self.drives:
                try:
                    if drive.read_state() is DriveState.OPERATION_ENABLED:
                        drive.write(odx.CONTROLWORD, cia402.QUICK_STOP)
                except Exception as error:
                    failures.append(f"node {drive.node_id}: {error}")
        if failures:
            logger.error("quick stop not confirmed (%d failures): %s", len(failures), failures[0])
        with self._lock:
            self.expect_enabled = False

    def ensure_not_enabled(self) -> None:
        """Read every statusword; quick-stop any drive still enabled (a last check before leaving).
        """
        unconfirmed = []
        for drive in self.drives:
            try:
                state = drive.read_state()
                if state is DriveState.OPERATION_ENABLED:
                    logger.error("node %d still enabled at exit: quick stop", drive.node_id)
                    drive.write(odx.CONTROLWORD, cia402.QUICK_STOP)
            except Exception as error:
                unconfirmed.append(f"node {drive.node_id}: {error}")
        if unconfirmed:
            logger.error(
                "cannot confirm %d node(s) are stopped: %s", len(unconfirmed), unconfirmed[0]
            )

    def acknowledge(self) -> SafetyEvent | None:
        """Clear a safety stop (after fixing its cause).

        Returns:
            The event cleared, or None.
        """
        with self._lock:
            event, self.fault = self.fault, None
        return event

    def raise_if_stopped(self) -> None:
        """Raise in the caller's thread if the arm was stopped.

        Raises:
            CanError: the SYNC loop failed (once; the error is chained).
            SafetyStopError: a safety stop is in force.
        """
        if self.loop_error is not None:
            error, self.loop_error = self.loop_error, None
            raise CanError(f"control loop failed: {error}") from error
        if self.fault is not None:
            raise SafetyStopError(self.fault)

