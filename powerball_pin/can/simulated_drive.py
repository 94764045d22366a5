"""One simulated Powerball drive module: its state, motion model and CiA 402 state machine.

:class:`SimulatedDrive` holds what one module knows (SI units inside; the bus sees
milli-degrees): position, velocity, the interpolated-position set-point, the CiA 402 state
driven by the controlword (:mod:`.cia402`), and the first-order lag it follows::

    x(t + h) = s + (x(t) - s) exp(-h / tau),   dx/dt = (s - x) / tau

(``s`` the set-point applied at the last SYNC, ``tau`` the time constant). The bus behaviour of
the six modules (NMT, SDO, PDOs, SYNC, heartbeats, fault injection) is in
:mod:`.simulated_arm`; :class:`SimulationNetwork` is the network they share, on which a silent
node neither sends nor receives. All times are host ``time.monotonic()`` seconds.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import can
import canopen
from canopen.sdo import SdoArray, SdoRecord, SdoVariable

from . import cia402
from .cia402 import DriveState, OperationMode
from .protocol import COB_NMT, COB_RPDO1, COB_SDO_RX, COB_SYNC, ERROR_REGISTER_GENERIC, NODE_ID_MASK

MAX_LATENESS_S = 60.0
"""A frame stamped further in the past than this (s) is taken as arriving now (a foreign clock)."""


def bus_moment(timestamp: float | None) -> tuple[float, float]:
    """The moment a frame was on the bus, from its python-can stamp (the sender's ``time.time()``
    on the virtual bus): the simulated drives act at that moment, as real ones do on arrival,
    whatever the delay before this thread handled it.

    Args:
        timestamp: the frame's ``timestamp``, s (wall clock), or None.

    Returns:
        (host ``time.monotonic()``, host ``time.time()``) of that moment, s.
    """
    wall, now = time.time(), time.monotonic()
    lateness = wall - timestamp if timestamp else 0.0
    lateness = lateness if 0.0 <= lateness < MAX_LATENESS_S else 0.0
    return now - lateness, wall - lateness


ANSWER_LATENCY_S = 20e-6
"""Bus time of a drive's answer after the SYNC it answers, s (a real module: well under 1 ms)."""


class SimulationNetwork(canopen.Network):
    """A network whose silent nodes neither send nor receive (fault injection), and whose answers
    to a SYNC carry the drives' own (virtual) time on the bus.

    While :attr:`answer_time_s` is set (the simulation sets it to the SYNC's bus time stamp while
    it sends the TPDOs of that SYNC), frames are stamped ``answer_time_s + ANSWER_LATENCY_S``:
    the time a real module's answer would be on the bus, however late the simulation's own
    thread got to it. On python-can's ``virtual`` bus the stamp reaches the master as the
    frame's ``timestamp`` (``preserve_timestamps``); other frames carry the sending time.
    """

    def __init__(self) -> None:
        super().__init__()
        self.silent: set[int] = set()
        self.answer_time_s: float | None = None

    def send_message(self, can_id: int, data: bytes, remote: bool = False) -> None:
        """Send a frame, unless it comes from a silent node (NMT and SYNC always go).

        Args:
            can_id: the COB-ID.
            data: the payload.
            remote: a remote-transmission request.
        """
        if can_id not in (COB_NMT, COB_SYNC) and can_id & NODE_ID_MASK in self.silent:
            return
        if not self.bus:
            raise RuntimeError("Not connected to CAN bus")
        answer = self.answer_time_s
        message = can.Message(
            timestamp=time.time() if answer is None else answer + ANSWER_LATENCY_S,
            is_extended_id=can_id > 0x7FF, arbitration_id=can_id, data=data,
            is_remote_frame=remote,
        )
        with self.send_lock:
            self.bus.send(message)
        self.check()

    def notify(self, can_id: int, data: bytearray, timestamp: float) -> None:
        """Deliver a received frame, except RPDOs and SDO requests to a silent node.

        Args:
            can_id: the COB-ID.
            data: the payload.
            timestamp: the bus time stamp, s.
        """
        if (
            COB_RPDO1 <= can_id <= COB_SDO_RX + NODE_ID_MASK
            and can_id & NODE_ID_MASK in self.silent
        ):
            return  # RPDOs and SDO requests to a silent node are lost
        super().notify(can_id, data, timestamp)


@dataclass
class SimulatedDrive:
    """State of one simulated module (SI units inside, milli-degrees on the bus)."""

    node_id: int
    node: canopen.LocalNode
    position: float = 0.0
    velocity: float = 0.0
    setpoint: float = 0.0
    time_constant_s: float = 0.02
    state: DriveState = DriveState.SWITCH_ON_DISABLED
    controlword: int = 0
    mode: int = 0
    last_update: float = field(default_factory=time.monotonic)
    last_sync: float | None = None
    last_master_heartbeat: float | None = None
    master_id: int | None = None
    silent: bool = False
    feedback_hold_until: float = 0.0
    state_history: list[tuple[float, DriveState]] = field(default_factory=list)
    pending_sync_writes: dict[tuple[int, int], int] = field(default_factory=dict)
    emcy_sent: list[tuple[float, int]] = field(default_factory=list)
    sync_count: int = 0

    def set_state(self, state: DriveState, now: float) -> None:
        """Enter ``state``: the set-point jumps to the position (the drive holds where it is) and,
        unless enabled, the velocity is 0; the change is logged in :attr:`state_history`.

        Args:
            state: the new CiA 402 state.
            now: host ``time.monotonic()``, s.
        """
        if state is not self.state:
            if state is DriveState.OPERATION_ENABLED:
                self.setpoint = self.position  # hold where it is when enabled
            if state is not DriveState.OPERATION_ENABLED:
                self.setpoint = self.position
                self.velocity = 0.0
            self.state = state
            self.state_history.append((now, state))

    def ip_active(self) -> bool:
        """Whether interpolated-position mode runs: operation enabled, mode 7, bit 4 of the
        controlword set.

        Returns:
            True when set-points are followed.
        """
        return (
            self.state is DriveState.OPERATION_ENABLED
            and self.mode == OperationMode.INTERPOLATED_POSITION
            and bool(self.controlword & cia402.ENABLE_INTERPOLATION)
        )

    def integrate(self, now: float) -> None:
        """Advance the first-order lag to ``now`` with the current set-point (never backwards).

        Args:
            now: host ``time.monotonic()``, s.
        """
        h = max(0.0, now - self.last_update)
        self.last_update = max(now, self.last_update)
        if self.state is not DriveState.OPERATION_ENABLED:
            self.velocity = 0.0
            return
        decay = math.exp(-h / self.time_constant_s)
        self.position = self.setpoint + (self.position - self.setpoint) * decay
        self.velocity = (self.setpoint - self.position) / self.time_constant_s

    def statusword(self) -> int:
        """The statusword of the current state (bit 12 when interpolation is active).

        Returns:
            The 0x6041 value.
        """
        return cia402.statusword_for_state(self.state, ip_mode_active=self.ip_active())

    def first_time_in(self, states: Sequence[DriveState], after: float = -math.inf) -> float | None:
        """Host time the drive first entered one of ``states`` at or after ``after``.

        Args:
            states: the states looked for.
            after: host ``time.monotonic()``, s.

        Returns:
            The time, s, or None if it did not.
        """
        for moment, state in self.state_history:
            if moment >= after and state in states:
                return moment
        return None

    def od_value(self, index: int, subindex: int = 0) -> int:
        """The value of an object of this node's dictionary (as the master wrote it).

        Args:
            index: object index (e.g. ``odx.FOLLOWING_ERROR_WINDOW``).
            subindex: sub-index of a record or array member, 0 for a variable.

        Returns:
            The raw integer value (bus units, e.g. milli-degrees or ms).
        """
        entry = self.node.sdo[index]
        if subindex != 0:
            assert isinstance(entry, (SdoArray, SdoRecord))  # a sub-index addresses a member
            entry = entry[subindex]
        assert isinstance(entry, SdoVariable)
        return int(entry.raw)

    def fault(self, code: int, now: float) -> None:
        """Drop to the fault state and send an EMCY with ``code`` (error register: generic).

        Args:
            code: the EMCY error code (e.g. ``EMCY_FOLLOWING_ERROR``).
            now: host ``time.monotonic()`` s.
        """
        self.integrate(now)
        self.set_state(DriveState.FAULT, now)
        self.emcy_sent.append((now, code))
        self.node.emcy.send(code, ERROR_REGISTER_GENERIC)
