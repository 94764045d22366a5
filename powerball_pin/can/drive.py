"""One Powerball drive module seen from the master (a ``canopen.RemoteNode``).

PDO layout written by :meth:`Drive.map_pdos` (COB-IDs of the CiA 301
pre-defined connection set)::

    RPDO1 0x200+id  controlword 0x6040                     asynchronous (255): acts at once
    RPDO2 0x300+id  IP set-point 0x60C1:01 (mdeg)          synchronous (1): applied at the next SYNC
    TPDO1 0x180+id  statusword 0x6041, position 0x6064     synchronous (1): every SYNC
    TPDO2 0x280+id  velocity 0x606C (mdeg/s)               synchronous (1): every SYNC

Quick stop goes out on RPDO1, so it reaches the drive without waiting for a SYNC.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import canopen
from canopen.pdo.base import PdoMap

from ..errors import CanError, CanSettingError
from . import cia402
from . import object_dictionary as odx
from .cia402 import DriveState, OperationMode
from .protocol import (
    COB_RPDO1,
    COB_RPDO2,
    COB_SYNC,
    COB_TPDO1,
    COB_TPDO2,
    PDO_ASYNCHRONOUS,
    PDO_SYNCHRONOUS,
)
from .units import millidegree_to_radian, radian_to_millidegree


@dataclass(frozen=True)
class DriveFeedback:
    """The newest TPDO feedback of one drive: SI units, host receive times and the bus time."""

    node_id: int
    position: float  # rad
    statusword: int
    time_monotonic: float  # s, host monotonic clock at reception
    time_ns: int  # host wall clock (time.time_ns) at reception
    bus_time_ns: int = 0  # wall clock of the frame on the bus (python-can's stamp), ns

    @property
    def state(self) -> DriveState:
        """The CiA 402 state its statusword encodes."""
        return cia402.state_from_statusword(self.statusword)


def bus_time_ns(pdo_map: PdoMap, received_ns: int) -> int:
    """The bus time stamp of the PDO just received (python-can's ``Message.timestamp``: the
    kernel's receive time on SocketCAN, the sender's time on the ``virtual`` bus), falling back
    to the host receive time when the interface gives none.

    Args:
        pdo_map: the PDO whose ``timestamp`` canopen set from the frame, s (wall clock).
        received_ns: host ``time.time_ns()`` at reception, the fallback.

    Returns:
        The wall-clock time of the frame, ns.
    """
    stamp = pdo_map.timestamp
    if not stamp or abs(stamp * 1e9 - received_ns) > 60e9:  # none, or not a wall-clock stamp
        return received_ns
    return round(stamp * 1e9)


class DriveError(CanError):
    """A drive did not do what it was told (names the node)."""


class Drive:
    """Master-side handle of one drive: SDO configuration, CiA 402 steps, PDO I/O.

    Args:
        network: the connected CANopen network.
        node_id: the drive's node id (1..127).
        sdo_timeout_s: SDO response timeout, s.
    """

    def __init__(self, network: canopen.Network, node_id: int, sdo_timeout_s: float = 0.3):
        self.node_id = node_id
        self.node: canopen.RemoteNode = network.add_node(
            node_id, odx.drive_object_dictionary(node_id)
        )
        self.node.sdo.RESPONSE_TIMEOUT = sdo_timeout_s
        self.feedback: DriveFeedback | None = None
        self.velocity: float = 0.0  # rad/s, newest TPDO2
        self.velocity_time_monotonic: float | None = None
        self.velocity_bus_time_ns: int = 0  # bus time of the newest TPDO2, ns (see bus_time_ns)
        self._io_lock = threading.Lock()
        self._feedback_callbacks: list[Callable[[Drive, DriveFeedback], None]] = []
        self._velocity_callbacks: list[Callable[[Drive], None]] = []
        self._mapped = False

    # --- SDO configuration ------------------------------------------------------------
    def write(self, index: int, value: int, subindex: int | None = None) -> None:
        """SDO download (confirmed).

        Args:
            index: object index.
            value: the raw value (bus units).
            subindex: sub-index of a record or array member, None for a variable.

        Raises:
            DriveError: the transfer failed or was aborted (naming the node and object).
        """
        try:
            entry = self.node.sdo[index] if subindex is None else self.node.sdo[index][subindex]
            entry.raw = value
        except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as error:
            where = f"0x{index:04X}" + ("" if subindex is None else f":{subindex:02X}")
            raise DriveError(
                f"node {self.node_id}: writing {value} to {where} failed: {error}"
            ) from error

    def read(self, index: int, subindex: int | None = None) -> int:
        """SDO upload.

        Args:
            index: object index.
            subindex: sub-index of a record or array member, None for a variable.

        Returns:
            The raw value (bus units).

        Raises:
            DriveError: the transfer failed or was aborted (naming the node and object).
        """
        try:
            entry = self.node.sdo[index] if subindex is None else self.node.sdo[index][subindex]
            return int(entry.raw)
        except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as error:
            where = f"0x{index:04X}" + ("" if subindex is None else f":{subindex:02X}")
            raise DriveError(f"node {self.node_id}: reading {where} failed: {error}") from error

    def configure(self, producer_heartbeat_ms: int, master_node_id: int, consumer_heartbeat_ms: int,
                  sync_period_s: float, sync_loss_timeout_ms: int | None = None) -> int:
        """Heartbeats (0x1017, 0x1016), SYNC (0x1005, 0x1006), interpolation period (0x60C2),
        mode 7.

        Never switches the SYNC-loss timeout 0x200E off: writes ``sync_loss_timeout_ms`` if given,
        otherwise reads it and refuses a drive on which it is 0.

        Args:
            producer_heartbeat_ms: the drive's heartbeat period, ms.
            master_node_id: the master's node id (whose heartbeat the drive consumes).
            consumer_heartbeat_ms: how long the drive waits for the master's heartbeat, ms.
            sync_period_s: SYNC period, a whole number of ms in 1..255, s.
            sync_loss_timeout_ms: 0x200E to write (> 0), or None to keep the drive's.

        Returns:
            The 0x200E value in force, ms.

        Raises:
            CanSettingError: a SYNC period that is not whole ms in 1..255, or a timeout of 0.
            DriveError: an SDO failed, or 0x200E is 0 on the drive.
        """
        self.write(odx.PRODUCER_HEARTBEAT_TIME, producer_heartbeat_ms)
        self.write(odx.CONSUMER_HEARTBEAT_TIME, (master_node_id << 16) | consumer_heartbeat_ms, 1)
        self.write(odx.COB_ID_SYNC, COB_SYNC)
        self.write(odx.COMMUNICATION_CYCLE_PERIOD, round(sync_period_s * 1e6))
        period_ms = round(sync_period_s * 1000)
        if not 1 <= period_ms <= 255 or abs(period_ms - sync_period_s * 1000) > 1e-6:
            raise CanSettingError(
                f"SYNC period must be a whole number of milliseconds 1..255, got {sync_period_s} s"
            )
        self.write(odx.INTERPOLATION_TIME_PERIOD, period_ms, 1)
        self.write(odx.INTERPOLATION_TIME_PERIOD, -3, 2)
        if sync_loss_timeout_ms is not None:
            if sync_loss_timeout_ms <= 0:
                raise CanSettingError(
                    "the SYNC-loss timeout 0x200E must never be switched off (got 0)"
                )
            self.write(odx.SYNC_LOSS_TIMEOUT, sync_loss_timeout_ms)
        timeout = self.read(odx.SYNC_LOSS_TIMEOUT)
        if timeout == 0:
            raise DriveError(f"node {self.node_id}: SYNC-loss timeout 0x200E is switched off (0); "
                             "set it on the drive (or pass sync_loss_timeout_ms) before running")
        self.write(odx.MODES_OF_OPERATION, int(OperationMode.INTERPOLATED_POSITION))
        return timeout

    def map_pdos(self) -> None:
        """Write the PDO layout of the module docstring (node must be pre-operational)."""
        node_id = self.node_id
        layout = (
            (self.node.rpdo[1], COB_RPDO1, PDO_ASYNCHRONOUS, ((odx.CONTROLWORD, 0),)),
            (self.node.rpdo[2], COB_RPDO2, PDO_SYNCHRONOUS, ((odx.INTERPOLATION_DATA_RECORD, 1),)),
            (
                self.node.tpdo[1],
                COB_TPDO1,
                PDO_SYNCHRONOUS,
                ((odx.STATUSWORD, 0), (odx.POSITION_ACTUAL_VALUE, 0)),
            ),
            (self.node.tpdo[2], COB_TPDO2, PDO_SYNCHRONOUS, ((odx.VELOCITY_ACTUAL_VALUE, 0),)),
        )
        try:
            for pdo_map, cob_base, transmission, variables in layout:
                pdo_map.clear()
                for index, subindex in variables:
                    pdo_map.add_variable(index, subindex)
                pdo_map.cob_id = cob_base + node_id
                pdo_map.trans_type = transmission
                pdo_map.enabled = True
                pdo_map.save()
        except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as error:
            raise DriveError(f"node {node_id}: PDO mapping failed: {error}") from error
        if not self._mapped:
            self.node.tpdo[1].add_callback(self._on_tpdo1)
            self.node.tpdo[2].add_callback(self._on_tpdo2)
            self._mapped = True

    # --- PDO I/O ----------------------------------------------------------------------
    def add_feedback_callback(self, callback: Callable[[Drive, DriveFeedback], None]) -> None:
        """Register a callback for every TPDO1 (statusword and position), run in the bus thread.

        Args:
            callback: called with the drive and its new :class:`DriveFeedback`.
        """
        self._feedback_callbacks.append(callback)

    def add_velocity_callback(self, callback: Callable[[Drive], None]) -> None:
        """Register a callback for every TPDO2 (velocity), run in the bus thread.

        Args:
            callback: called with the drive.
        """
        self._velocity_callbacks.append(callback)

    def _on_tpdo1(self, pdo_map: PdoMap) -> None:
        received_ns = time.time_ns()
        feedback = DriveFeedback(self.node_id, millidegree_to_radian(int(pdo_map.map[1].raw)),
                                 int(pdo_map.map[0].raw), time.monotonic(), received_ns,
                                 bus_time_ns(pdo_map, received_ns))
        self.feedback = feedback
        for callback in self._feedback_callbacks:
            callback(self, feedback)

    def _on_tpdo2(self, pdo_map: PdoMap) -> None:
        self.velocity = millidegree_to_radian(int(pdo_map.map[0].raw))
        self.velocity_time_monotonic = time.monotonic()
        self.velocity_bus_time_ns = bus_time_ns(pdo_map, time.time_ns())
        for callback in self._velocity_callbacks:
            callback(self)

    def send_controlword(self, controlword: int) -> None:
        """Controlword over RPDO1 (unconfirmed, acts at once).

        Args:
            controlword: the value for 0x6040.
        """
        with self._io_lock:
            pdo_map = self.node.rpdo[1]
            pdo_map.map[0].raw = controlword
            pdo_map.transmit()

    def send_setpoint(self, position: float) -> None:
        """Interpolated-position set-point over RPDO2; the drive applies it at the next SYNC.

        Args:
            position: rad (sent as INTEGER32 milli-degrees).

        Raises:
            CanSettingError: a non-finite angle or one outside INTEGER32 milli-degrees.
        """
        with self._io_lock:
            pdo_map = self.node.rpdo[2]
            pdo_map.map[0].raw = radian_to_millidegree(position)
            pdo_map.transmit()

    # --- CiA 402 ----------------------------------------------------------------------
    def read_state(self) -> DriveState:
        """The CiA 402 state from the statusword 0x6041 over SDO.

        Returns:
            The state.

        Raises:
            DriveError: the SDO failed.
            CanSettingError: a statusword that encodes no state.
        """
        return cia402.state_from_statusword(self.read(odx.STATUSWORD))

    def read_position(self) -> float:
        """Actual position 0x6064 over SDO.

        Returns:
            The position, rad.

        Raises:
            DriveError: the SDO failed.
        """
        return millidegree_to_radian(self.read(odx.POSITION_ACTUAL_VALUE))

    def wait_for_state(self, expected: DriveState, timeout_s: float) -> DriveState:
        """Poll the state over SDO (every 2 ms) until it is ``expected``.

        Args:
            expected: the state to wait for.
            timeout_s: how long to wait, s.

        Returns:
            The state reached (``expected``).

        Raises:
            DriveError: another state after ``timeout_s``, or an SDO failed.
        """
        deadline = time.monotonic() + timeout_s
        state = self.read_state()
        while state is not expected:
            if time.monotonic() > deadline:
                raise DriveError(f"node {self.node_id}: expected CiA 402 state '{expected.value}', "
                                 f"drive reports '{state.value}'")
            time.sleep(0.002)
            state = self.read_state()
        return state

    def enable(self, timeout_s: float = 0.5, interpolation: bool = True) -> None:
        """Step the CiA 402 state machine to operation enabled, checking every step (SDO).

        Args:
            timeout_s: how long each step may take, s.
            interpolation: enable interpolated-position mode (bit 4) in the last step.

        Raises:
            DriveError: a step not reached in time, or an SDO failed.
            CanSettingError: a state the master cannot enable from.
        """
        state = self.read_state()
        if state is DriveState.FAULT:
            self.write(
                odx.CONTROLWORD, cia402.DISABLE_VOLTAGE
            )  # bit 7 low: the reset needs a rising edge
        for controlword in cia402.controlwords_to_enable(state, interpolation):
            self.write(odx.CONTROLWORD, controlword)
            self.wait_for_state(cia402.expected_state_after(controlword), timeout_s)

    def shutdown(self) -> None:
        """Disable the drive (controlword shutdown -> ready to switch on; the brake holds).

        From quick stop, disable voltage follows (quick stop leaves only that way). Each SDO write
        is confirmed by the drive, so no state polling (and no timeout) is needed here.

        Raises:
            DriveError: the drive is still enabled afterwards, or an SDO failed.
        """
        self.write(odx.CONTROLWORD, cia402.SHUTDOWN)
        state = self.read_state()
        if state is DriveState.QUICK_STOP_ACTIVE:
            self.write(odx.CONTROLWORD, cia402.DISABLE_VOLTAGE)
        if self.read_state() is DriveState.OPERATION_ENABLED:
            raise DriveError(f"node {self.node_id}: still enabled after shutdown")

    def quick_stop(self) -> None:
        """Quick stop over RPDO1 (unconfirmed, immediate); over SDO while the PDOs are not mapped
        yet."""
        if self._mapped:
            self.send_controlword(cia402.QUICK_STOP)
        else:
            self.write(odx.CONTROLWORD, cia402.QUICK_STOP)
