"""What every node reports: NMT state, CiA 402 state, statusword, position (``powerball arm
status``)."""

from __future__ import annotations

from collections.abc import Sequence

from ..model.robot_model import DHJoint
from . import object_dictionary as odx
from .cia402 import DriveState, state_from_statusword
from .config import NodeStatus
from .drive import Drive, DriveError
from .protocol import nmt_state_name
from .watchdog import HeartbeatMonitor


def node_statuses(
    drives: Sequence[Drive], joints: Sequence[DHJoint], heartbeats: HeartbeatMonitor
) -> list[NodeStatus]:
    """One status line per node, read over SDO; a node that does not answer reads "unknown".

    Args:
        drives: the drives, in joint order.
        joints: the model's joints (their names label the lines).
        heartbeats: the monitor holding each node's last NMT state.

    Returns:
        One :class:`~.config.NodeStatus` per drive (position in rad, ``None`` if unread).
    """
    lines = []
    for drive, joint in zip(drives, joints, strict=True):
        nmt = heartbeats.state(drive.node_id)
        try:
            word = drive.read(odx.STATUSWORD)
            state = state_from_statusword(word).value
            position = drive.read_position()
        except (DriveError, ValueError) as error:
            word, state, position = None, f"unknown ({error})", None
        lines.append(NodeStatus(drive.node_id, joint.name, nmt_state_name(nmt), state, position,
                                word))
    return lines


def nodes_enabled(states: Sequence[DriveState]) -> list[int]:
    """Indices of the states that are operation enabled.

    Args:
        states: drive states, one per joint.

    Returns:
        The indices whose state is ``OPERATION_ENABLED``.
    """
    return [i for i, state in enumerate(states) if state is DriveState.OPERATION_ENABLED]
