"""CiA 301 protocol constants the master and the simulated drives use: NMT commands and states,
COB-IDs.

Object dictionary indices (0x6040 controlword, ...) are in :mod:`.object_dictionary`,
CiA 402 controlwords and statusword bits in :mod:`.cia402`.
"""

from __future__ import annotations

# NMT commands (first data byte of the NMT message, COB-ID 0; second byte = node id, 0 = all nodes)
NMT_START = 0x01
NMT_STOP = 0x02
NMT_ENTER_PRE_OPERATIONAL = 0x80
NMT_RESET_NODE = 0x81
NMT_RESET_COMMUNICATION = 0x82

# NMT states as heartbeats report them (data byte 0, bit 7 = toggle, masked off)
NMT_BOOT_UP = 0
NMT_STOPPED = 4
NMT_OPERATIONAL = 5
NMT_PRE_OPERATIONAL = 127
NMT_STATE_MASK = 0x7F
NMT_STATE_NAMES = {NMT_BOOT_UP: "boot-up", NMT_STOPPED: "stopped", NMT_OPERATIONAL: "operational",
                   NMT_PRE_OPERATIONAL: "pre-operational"}

# COB-IDs (function code base + node id), predefined connection set
COB_NMT = 0x000
COB_SYNC = 0x080
COB_EMCY = 0x080  # + node id
COB_TPDO1 = 0x180
COB_RPDO1 = 0x200
COB_TPDO2 = 0x280
COB_RPDO2 = 0x300
COB_SDO_TX = 0x580  # server -> client (node answers)
COB_SDO_RX = 0x600  # client -> server (requests to the node)
COB_HEARTBEAT = 0x700
NODE_ID_MASK = 0x7F

PDO_SYNCHRONOUS = 1  # transmission type: every SYNC
PDO_ASYNCHRONOUS = 255  # transmission type: on change / at once

MANUFACTURER_AREA = (
    0x2000  # object indices from here on are manufacturer specific (kept by a communication reset)
)

EMCY_LENGTH = 8  # bytes of an EMCY frame: code (2), error register (1), manufacturer data (5)
EMCY_ERROR_RESET_MASK = 0xFF00  # an EMCY whose code has no bits here is "error reset / no error"

# EMCY error codes the drives (and the simulated drives) send (CiA 301 / CiA 402 table; see
# watchdog.describe_emcy)
EMCY_OVER_CURRENT = 0x2310
EMCY_EXCESS_TEMPERATURE = 0x4310
EMCY_SYNC_LOST = 0x8100
EMCY_HEARTBEAT_ERROR = 0x8130
EMCY_FOLLOWING_ERROR = 0x8611
ERROR_REGISTER_GENERIC = 0x01  # error register 0x1001, bit 0
ERROR_REGISTER_TEMPERATURE = 0x08  # bit 3
CONSUMER_HEARTBEAT_TIME_MASK = (
    0xFFFF  # 0x1016 sub-entry: bits 0-15 time in ms, bits 16-22 the node id
)


def nmt_state_name(state: int | None) -> str:
    """The name of an NMT state as a heartbeat reports it.

    Args:
        state: the state byte (toggle bit masked off), or ``None`` when no heartbeat arrived.

    Returns:
        "boot-up", "stopped", "operational", "pre-operational", the number for another value,
        or "none".
    """
    return "none" if state is None else NMT_STATE_NAMES.get(state, str(state))
