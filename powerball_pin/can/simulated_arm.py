"""A CANopen slave emulation of the six Powerball drive modules.

Each module is a ``canopen.LocalNode`` with the object dictionary of
:mod:`.object_dictionary` on its own ``canopen.Network`` (by default the
python-can ``virtual`` interface, so a master on the same channel talks to it
as to the real arm). A module:

- boots (boot-up message), answers NMT, SDO and heartbeats (0x1017),
- reads the PDO mapping the master wrote (0x1400.., 0x1600.., 0x1800.., 0x1A00..)
  when it is started (NMT operational), applies synchronous RPDOs and sends its
  synchronous TPDOs on every SYNC,
- runs the CiA 402 state machine (:mod:`.cia402`) from the controlword,
- follows the interpolated-position set-point with a first-order lag (the state and the
  motion model of one module are :class:`~.simulated_drive.SimulatedDrive`),
- monitors the master's heartbeat (0x1016) and the SYNC (0x200E, in ms): loss
  of either while enabled drops it to fault with an EMCY (0x8130, 0x8100),
- raises a following error (EMCY 0x8611, fault) when the set-point is more than
  0x6065 milli-degrees from the position.

With ``record_truth=True`` it keeps the true positions at every SYNC (host
``time.time_ns()``), from which tests make simulated tracker data.

Fault injection: :meth:`SimulatedArm.stop_responding`, :meth:`~SimulatedArm.delay_feedback`,
:meth:`~SimulatedArm.send_emcy`, :meth:`~SimulatedArm.drop_to_fault`.
All times are host ``time.monotonic()`` seconds.
"""

from __future__ import annotations

import heapq
import logging
import struct
import threading
import time
from collections.abc import Sequence

import can
import canopen
import numpy as np
from canopen.pdo.base import PdoMap

from ..errors import CanSettingError
from . import cia402
from . import object_dictionary as odx
from .bus_threads import quiet_library_threads
from .cia402 import DriveState
from .protocol import (
    COB_HEARTBEAT,
    COB_NMT,
    COB_SYNC,
    CONSUMER_HEARTBEAT_TIME_MASK,
    EMCY_EXCESS_TEMPERATURE,
    EMCY_FOLLOWING_ERROR,
    EMCY_HEARTBEAT_ERROR,
    EMCY_OVER_CURRENT,
    EMCY_SYNC_LOST,
    ERROR_REGISTER_GENERIC,
    ERROR_REGISTER_TEMPERATURE,
    MANUFACTURER_AREA,
    NMT_ENTER_PRE_OPERATIONAL,
    NMT_RESET_COMMUNICATION,
    NMT_RESET_NODE,
    NMT_START,
    NODE_ID_MASK,
)
from .simulated_drive import SimulatedDrive, SimulationNetwork, bus_moment
from .units import millidegree_to_radian, radian_to_millidegree

logger = logging.getLogger(__name__)

DEFAULT_NODE_IDS: tuple[int, ...] = (3, 4, 5, 6, 7, 8)


class SimulatedArm:
    """Six simulated Powerball modules on a python-can bus (default: ``virtual``).

    Use as a context manager::

        with SimulatedArm(channel="rehearsal") as sim, \
                Arm(model, ArmConfig(channel="rehearsal")) as arm:
            ...

    Args:
        channel: the bus channel (the master uses the same).
        interface: the python-can interface.
        node_ids: the modules' node ids, joint order.
        initial_positions: (dof,) start positions, rad (default zeros).
        time_constant_s: the first-order lag of every module, s.
        supervision_period_s: period of the heartbeat / SYNC-loss supervision thread, s.
        record_truth: keep the true positions at every SYNC in :attr:`truth`.

    Raises:
        CanSettingError: a time constant that is not positive, or start positions of the wrong
            shape.
    """

    def __init__(
        self,
        channel: str = "powerball",
        interface: str = "virtual",
        node_ids: Sequence[int] = DEFAULT_NODE_IDS,
        initial_positions: Sequence[float] | None = None,
        time_constant_s: float = 0.02,
        supervision_period_s: float = 0.005,
        record_truth: bool = False,
    ):
        if not time_constant_s > 0.0:
            raise CanSettingError(
                f"simulated time constant must be positive seconds, got {time_constant_s}"
            )
        self.channel = channel
        self.interface = interface
        self.node_ids = tuple(node_ids)
        q0 = (
            np.zeros(len(self.node_ids))
            if initial_positions is None
            else np.asarray(initial_positions, float)
        )
        if q0.shape != (len(self.node_ids),):
            raise CanSettingError(
                f"initial_positions needs {len(self.node_ids)} angles (rad), got shape {q0.shape}"
            )
        self._initial = q0
        self.time_constant_s = time_constant_s
        self.supervision_period_s = supervision_period_s
        self.network = SimulationNetwork()
        self.drives: dict[int, SimulatedDrive] = {}
        self._lock = threading.RLock()
        self._delayed: list[tuple[float, int, int, bytes]] = []
        self._delayed_counter = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._rpdo_callbacks: set[int] = set()
        self._backlog_s = 0.0  # how far behind the bus this simulation's bus thread is, s
        self.record_truth = record_truth
        self.truth: list[tuple[int, np.ndarray]] = []
        """With ``record_truth``: (host ``time.time_ns()``, true positions in rad) at every SYNC."""

    # --- life cycle --------------------------------------------------------------------
    def start(self) -> SimulatedArm:
        """Connect, create the six nodes, boot them and start the supervision thread.

        Returns:
            The simulated arm.
        """
        quiet_library_threads()
        self.network.NOTIFIER_CYCLE = 0.1
        # on the virtual bus the drives' answers carry their own time (SimulationNetwork)
        options = {"preserve_timestamps": True} if self.interface == "virtual" else {}
        self.network.connect(interface=self.interface, channel=self.channel, bitrate=500_000,
                             **options)
        now = time.monotonic()
        for node_id, q in zip(self.node_ids, self._initial, strict=True):
            node = canopen.LocalNode(node_id, odx.drive_object_dictionary(node_id))
            self.network.add_node(node)
            drive = SimulatedDrive(node_id, node, position=float(q), setpoint=float(q),
                                   time_constant_s=self.time_constant_s, last_update=now)
            drive.state_history.append((now, drive.state))
            self.drives[node_id] = drive
            node.add_read_callback(self._reader(drive))
            node.add_write_callback(self._writer(drive))
        self.network.subscribe(COB_NMT, self._on_nmt)
        self.network.subscribe(COB_SYNC, self._on_sync)
        for drive in self.drives.values():
            self._boot(drive)
        self._stop.clear()
        self._thread = threading.Thread(target=self._supervise, name="simulated-arm", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop the thread and the heartbeats, disconnect."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        for drive in self.drives.values():
            drive.node.nmt.stop_heartbeat()
        if self.network.bus is not None:
            self.network.disconnect()

    def __enter__(self) -> SimulatedArm:
        return self.start()

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # --- inspection --------------------------------------------------------------------
    def drive(self, node_id: int) -> SimulatedDrive:
        """The simulated module with ``node_id``.

        Args:
            node_id: one of :attr:`node_ids`.

        Returns:
            Its live state (the simulation's threads update it; for inspection in tests).
        """
        return self.drives[node_id]

    def positions(self) -> np.ndarray:
        """Current joint positions, integrated to now.

        Returns:
            (dof,) rad, node order.
        """
        with self._lock:
            now = time.monotonic()
            for drive in self.drives.values():
                drive.integrate(now)
            return np.array([self.drives[n].position for n in self.node_ids])

    def states(self) -> dict[int, DriveState]:
        """Every module's CiA 402 state.

        Returns:
            Node id -> state.
        """
        with self._lock:
            return {node_id: drive.state for node_id, drive in self.drives.items()}

    # --- fault injection ---------------------------------------------------------------
    def stop_responding(self, node_id: int) -> float:
        """Node ``node_id`` falls silent (no PDO, SDO, heartbeat, EMCY; ignores requests).

        Args:
            node_id: the node.

        Returns:
            Host ``time.monotonic()`` of the fault, s.
        """
        with self._lock:
            drive = self.drives[node_id]
            drive.silent = True
            self.network.silent.add(node_id)
            drive.node.nmt.stop_heartbeat()
            return time.monotonic()

    def delay_feedback(self, node_id: int, seconds: float) -> float:
        """Hold back a node's TPDOs for ``seconds``, then release them in a burst (a feedback gap).

        Args:
            node_id: the node.
            seconds: how long, s.

        Returns:
            Host ``time.monotonic()`` of the start of the gap, s.
        """
        with self._lock:
            now = time.monotonic()
            self.drives[node_id].feedback_hold_until = now + seconds
            return now

    def send_emcy(self, node_id: int, code: int = EMCY_EXCESS_TEMPERATURE,
                  register: int = ERROR_REGISTER_TEMPERATURE) -> float:
        """Node ``node_id`` sends an EMCY and keeps running.

        Args:
            node_id: the node.
            code: the EMCY error code (default: excess temperature).
            register: the error register byte.

        Returns:
            Host ``time.monotonic()`` of the EMCY, s.
        """
        with self._lock:
            now = time.monotonic()
            drive = self.drives[node_id]
            drive.emcy_sent.append((now, code))
            drive.node.emcy.send(code, register)
            return now

    def drop_to_fault(
        self, node_id: int, code: int = EMCY_OVER_CURRENT, send_emcy: bool = True
    ) -> float:
        """Node ``node_id`` goes to the fault state, with or without an EMCY.

        Args:
            node_id: the node.
            code: the EMCY error code (default: over-current).
            send_emcy: send the EMCY.

        Returns:
            Host ``time.monotonic()`` of the fault, s.
        """
        with self._lock:
            now = time.monotonic()
            drive = self.drives[node_id]
            drive.integrate(now)
            drive.set_state(DriveState.FAULT, now)
            if send_emcy:
                drive.emcy_sent.append((now, code))
                drive.node.emcy.send(code, ERROR_REGISTER_GENERIC)
            return now

    # --- CANopen behaviour ---------------------------------------------------------------
    def _boot(self, drive: SimulatedDrive) -> None:
        node = drive.node
        node.nmt.stop_heartbeat()
        node.nmt.send_command(NMT_RESET_NODE)  # -> INITIALISING: sends the boot-up message
        node.nmt.send_command(
            NMT_ENTER_PRE_OPERATIONAL
        )  # -> PRE-OPERATIONAL: starts the heartbeat from 0x1017

    def _on_nmt(self, can_id: int, data: bytearray, timestamp: float) -> None:
        command, target = struct.unpack_from("BB", data)
        with self._lock:
            now = time.monotonic()
            for drive in self.drives.values():
                if target not in (0, drive.node_id) or drive.silent:
                    continue
                if command in (NMT_RESET_NODE, NMT_RESET_COMMUNICATION):
                    drive.integrate(now)
                    for index in list(drive.node.data_store):
                        if index < MANUFACTURER_AREA or command == NMT_RESET_NODE:
                            del drive.node.data_store[index]
                    if command == NMT_RESET_NODE:
                        drive.set_state(DriveState.SWITCH_ON_DISABLED, now)
                        drive.mode = 0
                    drive.master_id = None
                    drive.last_master_heartbeat = None
                    self._boot(drive)
                elif command == NMT_START:
                    drive.node.rpdo.read()
                    drive.node.tpdo.read()
                    rpdo_maps = drive.node.rpdo.map
                    assert rpdo_maps is not None  # RPDO() always builds its maps
                    for pdo_map in rpdo_maps.values():
                        if id(pdo_map) not in self._rpdo_callbacks:
                            self._rpdo_callbacks.add(id(pdo_map))
                            pdo_map.add_callback(self._rpdo_receiver(drive))
                elif (
                    drive.state is DriveState.OPERATION_ENABLED
                ):  # leaving operational while enabled
                    drive.integrate(now)
                    drive.set_state(DriveState.QUICK_STOP_ACTIVE, now)

    def _rpdo_receiver(self, drive: SimulatedDrive):
        def on_rpdo(pdo_map: PdoMap) -> None:
            with self._lock:
                if drive.silent or drive.node.nmt.state != "OPERATIONAL":
                    return
                synchronous = pdo_map.trans_type is not None and pdo_map.trans_type <= 240
                for variable in pdo_map.map:
                    value = int(variable.raw)
                    if synchronous:
                        drive.pending_sync_writes[(variable.index, variable.subindex)] = value
                    else:
                        # acts when the frame was on the bus (a real drive: on arrival), however
                        # late this thread handles it
                        self._apply_write(drive, variable.index, variable.subindex, value,
                                          bus_moment(pdo_map.timestamp)[0])

        return on_rpdo

    def _reader(self, drive: SimulatedDrive):
        def read(index: int, subindex: int, od: object) -> int | None:
            if index not in (odx.STATUSWORD, odx.POSITION_ACTUAL_VALUE,
                             odx.VELOCITY_ACTUAL_VALUE, odx.MODES_OF_OPERATION_DISPLAY,
                             odx.CONTROLWORD):
                return None  # stored objects; reading them (e.g. 0x6065 at a SYNC) moves nothing
            with self._lock:
                drive.integrate(time.monotonic())
                if index == odx.STATUSWORD:
                    return drive.statusword()
                if index == odx.POSITION_ACTUAL_VALUE:
                    return radian_to_millidegree(drive.position)
                if index == odx.VELOCITY_ACTUAL_VALUE:
                    return radian_to_millidegree(drive.velocity)
                if index == odx.MODES_OF_OPERATION_DISPLAY:
                    return drive.mode
                if index == odx.CONTROLWORD:
                    return drive.controlword
                return None
        return read

    def _writer(self, drive: SimulatedDrive):
        def write(
            index: int, subindex: int, od: canopen.objectdictionary.ODVariable, data: bytes
        ) -> None:
            with self._lock:
                if index in (
                    odx.CONTROLWORD,
                    odx.MODES_OF_OPERATION,
                    odx.INTERPOLATION_DATA_RECORD,
                    odx.CONSUMER_HEARTBEAT_TIME,
                ):
                    self._apply_write(
                        drive, index, subindex, int(od.decode_raw(data)), time.monotonic()
                    )

        return write

    def _apply_write(
        self, drive: SimulatedDrive, index: int, subindex: int, value: int, now: float
    ) -> None:
        if index == odx.CONTROLWORD:
            drive.integrate(now)
            state = cia402.next_state(drive.state, value, drive.controlword)
            drive.controlword = value
            drive.set_state(state, now)
        elif index == odx.MODES_OF_OPERATION:
            drive.mode = value
        elif index == odx.INTERPOLATION_DATA_RECORD and subindex == 1:
            if drive.ip_active():
                target = millidegree_to_radian(value)
                window = millidegree_to_radian(drive.od_value(odx.FOLLOWING_ERROR_WINDOW))
                if abs(target - drive.position) > window:
                    drive.fault(EMCY_FOLLOWING_ERROR, now)
                else:
                    drive.setpoint = target
        elif index == odx.CONSUMER_HEARTBEAT_TIME and subindex == 1:
            drive.master_id = (value >> 16) & NODE_ID_MASK or None
            if drive.master_id is not None:
                self.network.subscribe(COB_HEARTBEAT + drive.master_id, self._on_master_heartbeat)

    def _on_master_heartbeat(self, can_id: int, data: bytearray, timestamp: float) -> None:
        now = bus_moment(timestamp)[0]
        with self._lock:
            for drive in self.drives.values():
                if drive.master_id is not None and can_id == COB_HEARTBEAT + drive.master_id:
                    drive.last_master_heartbeat = now

    def _on_sync(self, can_id: int, data: bytearray, timestamp: float) -> None:
        with self._lock:
            # Sample at the instant the SYNC was sent (python-can's virtual bus stamps messages with
            # the sender's time.time()), as a real drive does within microseconds; the simulation's
            # own thread may run milliseconds later on a loaded machine.
            now, sync_wall = bus_moment(timestamp)
            self._backlog_s = time.monotonic() - now
            self.network.answer_time_s = sync_wall  # the answers' bus time (virtual)
            try:
                for drive in self.drives.values():
                    if drive.silent:
                        continue
                    drive.last_sync = now
                    drive.sync_count += 1
                    drive.integrate(now)
                    if drive.node.nmt.state == "OPERATIONAL":
                        self._transmit_tpdos(drive, now)
                    pending, drive.pending_sync_writes = drive.pending_sync_writes, {}
                    for (index, subindex), value in pending.items():
                        self._apply_write(drive, index, subindex, value, now)
            finally:
                self.network.answer_time_s = None
            if self.record_truth:  # stamped with the SYNC's bus time, as the answers are
                self.truth.append((round(sync_wall * 1e9),
                                   np.array([self.drives[n].position for n in self.node_ids])))

    def _transmit_tpdos(self, drive: SimulatedDrive, now: float) -> None:
        values = {
            odx.STATUSWORD: drive.statusword(),
            odx.POSITION_ACTUAL_VALUE: radian_to_millidegree(drive.position),
            odx.VELOCITY_ACTUAL_VALUE: radian_to_millidegree(drive.velocity),
            odx.MODES_OF_OPERATION_DISPLAY: drive.mode,
        }
        tpdo_maps = drive.node.tpdo.map
        assert tpdo_maps is not None  # TPDO() always builds its maps
        for pdo_map in tpdo_maps.values():
            if (
                not pdo_map.enabled
                or pdo_map.trans_type is None
                or not 1 <= pdo_map.trans_type <= 240
            ):
                continue
            if drive.sync_count % pdo_map.trans_type:
                continue
            for variable in pdo_map.map:
                variable.raw = values.get(variable.index, 0)
            if now < drive.feedback_hold_until:
                self._delayed_counter += 1
                heapq.heappush(
                    self._delayed,
                    (
                        drive.feedback_hold_until,
                        self._delayed_counter,
                        pdo_map.cob_id,
                        bytes(pdo_map.data),
                    ),
                )
            else:
                pdo_map.transmit()

    def _supervise(self) -> None:
        """:meth:`_supervise_loop` until stopped; a bus that fails under it ends it with one log
        line (the drives' bus-off), not a thread traceback."""
        try:
            self._supervise_loop()
        except can.CanError as error:
            logger.warning("simulated arm: its bus failed (%s); the simulation stops", error)

    def _supervise_loop(self) -> None:
        """Heartbeat consumer, SYNC-loss timeout, release of held-back feedback."""
        while not self._stop.wait(self.supervision_period_s):
            with self._lock:
                now = time.monotonic()
                while self._delayed and self._delayed[0][0] <= now:
                    _, _, cob_id, data = heapq.heappop(self._delayed)
                    self.network.send_message(cob_id, data)
                now -= self._backlog_s  # the drives' time: as far as this thread has read the bus
                for drive in self.drives.values():
                    if drive.silent or drive.state is not DriveState.OPERATION_ENABLED:
                        continue
                    consumer = drive.node.data_store.get(odx.CONSUMER_HEARTBEAT_TIME, {}).get(1)
                    timeout_ms = (
                        struct.unpack("<L", consumer)[0] & CONSUMER_HEARTBEAT_TIME_MASK
                        if consumer
                        else 0
                    )
                    if (
                        timeout_ms
                        and drive.last_master_heartbeat is not None
                        and now - drive.last_master_heartbeat > timeout_ms / 1000.0
                    ):
                        logger.warning("simulated node %d: master heartbeat lost", drive.node_id)
                        drive.fault(EMCY_HEARTBEAT_ERROR, now)
                        continue
                    sync_loss_ms = drive.od_value(odx.SYNC_LOSS_TIMEOUT)
                    if (
                        sync_loss_ms
                        and drive.last_sync is not None
                        and now - drive.last_sync > sync_loss_ms / 1000.0
                    ):
                        logger.warning("simulated node %d: SYNC lost", drive.node_id)
                        drive.fault(EMCY_SYNC_LOST, now)
