"""Settings of the arm's bus, nodes and timing, and one status line per node."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import CanSettingError
from .watchdog import DEFAULT_FEEDBACK_LIMIT_S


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
    acceleration_time_s: float = 0.05
    """Acceleration limit per joint = its velocity limit / this time (s): full speed is reached in
    0.05 s."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "node_ids", tuple(int(n) for n in self.node_ids))
        if len(set(self.node_ids)) != len(self.node_ids) or not all(
            1 <= n <= 127 for n in self.node_ids
        ):
            raise CanSettingError(f"node ids must be distinct and in 1..127, got {self.node_ids}")
        if self.master_node_id in self.node_ids or not 1 <= self.master_node_id <= 127:
            raise CanSettingError(
                f"master node id {self.master_node_id} must be 1..127 and not a drive's id"
            )
        if not 10_000 <= self.bitrate <= 1_000_000:
            raise CanSettingError(f"CAN bit rate must be 10000..1000000 bit/s, got {self.bitrate}")
        if not 0.001 <= self.sync_period_s <= 0.255:
            raise CanSettingError(f"SYNC period must be 0.001..0.255 s, got {self.sync_period_s}")
        if not self.sync_period_s < self.feedback_limit_s <= 2.0:
            raise CanSettingError(f"feedback limit must exceed the SYNC period and be at most 2 s, "
                             f"got {self.feedback_limit_s} s")
        if not 0.01 <= self.sdo_timeout_s <= 10.0:
            raise CanSettingError(f"SDO timeout must be 0.01..10 s, got {self.sdo_timeout_s} s")
        if self.sync_loss_timeout_ms is not None and self.sync_loss_timeout_ms <= 0:
            raise CanSettingError("the SYNC-loss timeout 0x200E must never be switched off (0)")
        if self.heartbeat_timeout_s * 1000 <= self.producer_heartbeat_ms:
            raise CanSettingError(
                "heartbeat timeout must be longer than the drives' heartbeat period"
            )
        if self.consumer_heartbeat_ms <= self.master_heartbeat_ms:
            raise CanSettingError(
                "the drives' consumer heartbeat time must be longer than the master's heartbeat "
                "period"
            )
        if not 0.0 < self.acceleration_time_s <= 10.0:
            raise CanSettingError(
                f"acceleration time must be in (0, 10] s, got {self.acceleration_time_s}"
            )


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
        return self.line()

    def line(self, degrees: bool = False) -> str:
        """The status line, the position in rad (like every other printout) or deg.

        Args:
            degrees: print the position in degrees.

        Returns:
            ``node 3 (joint_3): NMT operational, CiA 402 ..., statusword 0x0237, position
            0.1234 rad``.
        """
        if self.position is None:
            position = "-"
        elif degrees:
            position = f"{math.degrees(self.position):9.3f} deg"
        else:
            position = f"{self.position:8.4f} rad"
        word = "-" if self.statusword is None else f"0x{self.statusword:04X}"
        return (
            f"node {self.node_id} ({self.joint}): NMT {self.nmt_state}, CiA 402 "
            f"{self.drive_state}, "
            f"statusword {word}, position {position}"
        )
