"""Safety monitors: feedback staleness, drive heartbeats, EMCY descriptions.

Pure logic on host monotonic times (seconds), no bus access, so it is tested
without CAN. :class:`powerball_pin.can.arm.Arm` feeds the monitors from the
bus callbacks and checks them from a watchdog thread every few milliseconds;
any :class:`SafetyEvent` puts every drive into quick stop.

The thesis saw joint feedback gaps of up to 1.8 s; the feedback watchdog stops
the arm when any node's newest position feedback is older than
``limit_s`` (default 0.1 s).
"""

from __future__ import annotations

import threading
from collections.abc import Iterable
from dataclasses import dataclass

from ..errors import CanError, CanSettingError

DEFAULT_FEEDBACK_LIMIT_S = 0.1

# CiA 301 / CiA 402 emergency error codes (the ones the Powerball modules and the simulation use).
EMCY_DESCRIPTIONS: dict[int, str] = {
    0x0000: "error reset / no error",
    0x1000: "generic error",
    0x2310: "continuous over-current",
    0x3210: "DC link over-voltage",
    0x3220: "DC link under-voltage",
    0x4310: "excess temperature drive",
    0x5000: "device hardware",
    0x6000: "device software",
    0x7121: "motor blocked",
    0x7305: "incremental sensor fault",
    0x8100: "communication (SYNC lost)",
    0x8130: "life guard or heartbeat error",
    0x8611: "following error",
    0xFF00: "device specific",
}

_EMCY_CLASSES: tuple[tuple[int, int, str], ...] = (
    (0x2000, 0xF000, "current"),
    (0x3000, 0xF000, "voltage"),
    (0x4000, 0xF000, "temperature"),
    (0x5000, 0xFF00, "device hardware"),
    (0x6000, 0xF000, "device software"),
    (0x7000, 0xFF00, "additional modules"),
    (0x8000, 0xF000, "monitoring"),
    (0x9000, 0xFF00, "external error"),
    (0xFF00, 0xFF00, "device specific"),
)


def describe_emcy(code: int) -> str:
    """A short text for an EMCY error code (exact code first, then its class)."""
    if code in EMCY_DESCRIPTIONS:
        return EMCY_DESCRIPTIONS[code]
    for value, mask, text in _EMCY_CLASSES:
        if code & mask == value:
            return text
    return "unknown"


@dataclass(frozen=True)
class SafetyEvent:
    """Why the arm was stopped. ``kind`` is one of :data:`EVENT_KINDS`."""

    kind: str
    message: str
    time_monotonic: float
    node_id: int | None = None
    emcy_code: int | None = None

    def __str__(self) -> str:
        return self.message


EVENT_KINDS = (
    "stale feedback",
    "heartbeat lost",
    "nmt state",
    "emcy",
    "drive fault",
    "exception",
    "interrupt",
)


class SafetyStopError(CanError):
    """Raised in the caller's thread after the arm was quick-stopped; ``.event`` says why."""

    def __init__(self, event: SafetyEvent):
        super().__init__(f"quick stop on all drives: {event.message}")
        self.event = event


class FeedbackWatchdog:
    """Trips when a node's newest position feedback is older than ``limit_s``.

    Disarmed until :meth:`arm` (no SYNC, no feedback); :meth:`arm` starts every
    node's clock at ``now`` so a node that never answers trips after ``limit_s``.
    """

    def __init__(self, node_ids: Iterable[int], limit_s: float = DEFAULT_FEEDBACK_LIMIT_S):
        if not limit_s > 0.0:
            raise CanSettingError(
                f"feedback watchdog limit must be positive seconds, got {limit_s}"
            )
        self.node_ids = tuple(node_ids)
        self.limit_s = float(limit_s)
        self._last: dict[int, float] = {}
        self._armed = False
        self._lock = threading.Lock()

    @property
    def armed(self) -> bool:
        return self._armed

    def arm(self, now: float) -> None:
        with self._lock:
            self._last = {node: max(now, self._last.get(node, now)) for node in self.node_ids}
            self._armed = True

    def disarm(self) -> None:
        self._armed = False

    def feed(self, node_id: int, now: float) -> None:
        """Record feedback from ``node_id`` received at host time ``now``."""
        with self._lock:
            self._last[node_id] = now

    def last_feedback(self, node_id: int) -> float | None:
        return self._last.get(node_id)

    def ages(self, now: float) -> dict[int, float]:
        with self._lock:
            return {node: now - self._last[node] for node in self.node_ids if node in self._last}

    def check(self, now: float) -> SafetyEvent | None:
        """The stalest node if it exceeds the limit (armed only), else ``None``."""
        if not self._armed:
            return None
        ages = self.ages(now)
        if not ages:
            return None
        node, age = max(ages.items(), key=lambda item: item[1])
        if age <= self.limit_s:
            return None
        return SafetyEvent(
            "stale feedback",
            f"node {node}: position feedback is {age * 1000:.0f} ms old "
            f"(limit {self.limit_s * 1000:.0f} ms)",
            now,
            node,
        )


class HeartbeatMonitor:
    """Monitors the drives' heartbeats (0x700 + node id) and their NMT state.

    Trips when a node's last heartbeat is older than ``timeout_s`` or, once
    :meth:`expect_state` was called, reports a different NMT state.
    """

    def __init__(self, node_ids: Iterable[int], timeout_s: float):
        if not timeout_s > 0.0:
            raise CanSettingError(f"heartbeat timeout must be positive seconds, got {timeout_s}")
        self.node_ids = tuple(node_ids)
        self.timeout_s = float(timeout_s)
        self._last: dict[int, float] = {}
        self._state: dict[int, int] = {}
        self._boot: dict[int, threading.Event] = {node: threading.Event() for node in self.node_ids}
        self._expected: int | None = None
        self._armed = False

    def beat(self, node_id: int, state: int, now: float) -> None:
        """Record a heartbeat (``state`` = NMT state byte, 0 = boot-up) at host time ``now``."""
        state &= 0x7F
        self._last[node_id] = now
        self._state[node_id] = state
        if state == 0 and node_id in self._boot:
            self._boot[node_id].set()

    def clear_boot_ups(self) -> None:
        for event in self._boot.values():
            event.clear()

    def wait_for_boot_ups(self, timeout_s: float) -> list[int]:
        """Wait for every node's boot-up; returns the node ids that did not boot."""
        missing = []
        for node, event in self._boot.items():
            if not event.wait(timeout_s):
                missing.append(node)
                timeout_s = 0.0
        return missing

    def state(self, node_id: int) -> int | None:
        return self._state.get(node_id)

    def last_heartbeat(self, node_id: int) -> float | None:
        return self._last.get(node_id)

    def arm(self, now: float, expected_state: int | None = None) -> None:
        for node in self.node_ids:
            self._last[node] = max(now, self._last.get(node, now))
        self._expected = expected_state
        self._armed = True

    def expect_state(self, state: int | None) -> None:
        self._expected = state

    def disarm(self) -> None:
        self._armed = False

    def check(self, now: float) -> SafetyEvent | None:
        if not self._armed:
            return None
        for node in self.node_ids:
            age = now - self._last.get(node, now)
            if age > self.timeout_s:
                return SafetyEvent(
                    "heartbeat lost",
                    f"node {node}: no heartbeat for {age * 1000:.0f} ms "
                    f"(timeout {self.timeout_s * 1000:.0f} ms)",
                    now,
                    node,
                )
            state = self._state.get(node)
            if self._expected is not None and state is not None and state != self._expected:
                return SafetyEvent("nmt state", f"node {node}: heartbeat reports NMT state {state} "
                                   f"instead of {self._expected}", now, node)
        return None
