"""The object dictionary we use for one Powerball drive module (CiA 301 + CiA 402).

Only the objects the master reads or writes are listed; the master (``canopen``
``RemoteNode``) and the simulated module (``LocalNode``) both build it with
:func:`drive_object_dictionary`. Positions are INTEGER32 milli-degrees,
velocities INTEGER32 milli-degrees per second (see :mod:`.units`).

0x200E is Schunk's SYNC-loss timeout. The master never switches it off (it
refuses to enable a drive whose 0x200E reads 0). We model it as UNSIGNED16 in
milliseconds; Schunk's documentation of its unit was not available to us, so the
master only reads it unless told to write a value.
"""

from __future__ import annotations

from collections.abc import Sequence

from canopen import objectdictionary as od

from ..errors import CanSettingError

# CiA 301 communication objects
DEVICE_TYPE = 0x1000
ERROR_REGISTER = 0x1001
COB_ID_SYNC = 0x1005
COMMUNICATION_CYCLE_PERIOD = 0x1006  # microseconds
CONSUMER_HEARTBEAT_TIME = 0x1016  # sub 1: (node id << 16) | time in ms
PRODUCER_HEARTBEAT_TIME = 0x1017  # ms
RPDO_COMMUNICATION = 0x1400
RPDO_MAPPING = 0x1600
TPDO_COMMUNICATION = 0x1800
TPDO_MAPPING = 0x1A00
# Schunk
SYNC_LOSS_TIMEOUT = 0x200E  # ms (assumed unit); never 0 (= off)
# CiA 402
CONTROLWORD = 0x6040
STATUSWORD = 0x6041
QUICK_STOP_OPTION_CODE = 0x605A
MODES_OF_OPERATION = 0x6060
MODES_OF_OPERATION_DISPLAY = 0x6061
POSITION_ACTUAL_VALUE = 0x6064  # mdeg
FOLLOWING_ERROR_WINDOW = 0x6065  # mdeg
VELOCITY_ACTUAL_VALUE = 0x606C  # mdeg/s
TARGET_POSITION = 0x607A  # mdeg
PROFILE_VELOCITY = 0x6081  # mdeg/s
INTERPOLATION_DATA_RECORD = 0x60C1  # sub 1: position set-point, mdeg
INTERPOLATION_TIME_PERIOD = 0x60C2  # sub 1: value, sub 2: power of ten (-3 = ms)
TARGET_VELOCITY = 0x60FF  # mdeg/s
SUPPORTED_DRIVE_MODES = 0x6502

PDO_COUNT = 2
"""RPDOs and TPDOs per drive: RPDO1 controlword, RPDO2 IP set-point, TPDO1 statusword+position,
TPDO2 velocity."""

DEFAULT_SYNC_LOSS_TIMEOUT_MS = 200


def _variable(name: str, index: int, subindex: int, data_type: int, access: str = "rw",
              default: int | None = 0, mappable: bool = False, unit: str = "") -> od.ODVariable:
    variable = od.ODVariable(name, index, subindex)
    variable.data_type = data_type
    variable.access_type = access
    variable.default = default
    variable.pdo_mappable = mappable
    variable.unit = unit
    return variable


def _add_variable(
    dictionary: od.ObjectDictionary, name: str, index: int, data_type: int, **kwargs
) -> None:
    dictionary.add_object(_variable(name, index, 0, data_type, **kwargs))


def _add_record(dictionary: od.ObjectDictionary, name: str, index: int,
                members: Sequence[tuple[int, str, int, str, int | None, bool]]) -> None:
    record = od.ODRecord(name, index)
    for subindex, member_name, data_type, access, default, mappable in members:
        record.add_member(
            _variable(member_name, index, subindex, data_type, access, default, mappable)
        )
    dictionary.add_object(record)


def drive_object_dictionary(node_id: int) -> od.ObjectDictionary:
    """The object dictionary of the drive with CANopen ``node_id``.

    Args:
        node_id: 1..127.

    Returns:
        The dictionary (bit rate 500 kbit/s; the objects listed in the module docstring, units
        in milli-degrees and ms where the drive uses them).

    Raises:
        CanSettingError: a node id outside 1..127.
    """
    if not 1 <= node_id <= 127:
        raise CanSettingError(f"CANopen node id must be 1..127, got {node_id}")
    d = od.ObjectDictionary()
    d.node_id = node_id
    d.bitrate = 500_000
    _add_communication_objects(d, node_id)
    _add_drive_objects(d)
    return d


def _add_communication_objects(d: od.ObjectDictionary, node_id: int) -> None:
    """CiA 301 objects: device type, error register, SYNC, heartbeats and the PDO parameters
    (COB-IDs from ``node_id``, every PDO disabled until the master maps it)."""
    _add_variable(d, "Device type", DEVICE_TYPE, od.UNSIGNED32, access="ro", default=0x00020192)
    _add_variable(d, "Error register", ERROR_REGISTER, od.UNSIGNED8, access="ro")
    _add_variable(d, "COB-ID SYNC", COB_ID_SYNC, od.UNSIGNED32, default=0x80)
    _add_variable(
        d, "Communication cycle period", COMMUNICATION_CYCLE_PERIOD, od.UNSIGNED32, unit="us"
    )
    consumer = od.ODArray("Consumer heartbeat time", CONSUMER_HEARTBEAT_TIME)
    consumer.add_member(
        _variable("Number of entries", CONSUMER_HEARTBEAT_TIME, 0, od.UNSIGNED8, "ro", 1)
    )
    consumer.add_member(
        _variable("Consumer heartbeat time 1", CONSUMER_HEARTBEAT_TIME, 1, od.UNSIGNED32)
    )
    d.add_object(consumer)
    _add_variable(d, "Producer heartbeat time", PRODUCER_HEARTBEAT_TIME, od.UNSIGNED16, unit="ms")
    for number in range(PDO_COUNT):
        for base, kind, cob_base in (
            (RPDO_COMMUNICATION, "RPDO", 0x200),
            (TPDO_COMMUNICATION, "TPDO", 0x180),
        ):
            cob_id = 0x8000_0000 | (cob_base + 0x100 * number + node_id)
            _add_record(d, f"{kind} {number + 1} communication parameter", base + number, [
                (0, "Highest sub-index supported", od.UNSIGNED8, "ro", 5, False),
                (1, "COB-ID", od.UNSIGNED32, "rw", cob_id, False),
                (2, "Transmission type", od.UNSIGNED8, "rw", 255, False),
                (3, "Inhibit time", od.UNSIGNED16, "rw", 0, False),
                (5, "Event timer", od.UNSIGNED16, "rw", 0, False),
            ])
        for base, kind in ((RPDO_MAPPING, "RPDO"), (TPDO_MAPPING, "TPDO")):
            members = [(0, "Number of mapped objects", od.UNSIGNED8, "rw", 0, False)]
            members += [
                (sub, f"Mapped object {sub}", od.UNSIGNED32, "rw", 0, False) for sub in range(1, 9)
            ]
            _add_record(d, f"{kind} {number + 1} mapping parameter", base + number, members)


def _add_drive_objects(d: od.ObjectDictionary) -> None:
    """CiA 402 objects: controlword, statusword, modes, positions and velocities (mdeg, mdeg/s),
    interpolation data, supported modes."""
    _add_variable(
        d,
        "SYNC-loss timeout",
        SYNC_LOSS_TIMEOUT,
        od.UNSIGNED16,
        default=DEFAULT_SYNC_LOSS_TIMEOUT_MS,
        unit="ms",
    )
    _add_variable(d, "Controlword", CONTROLWORD, od.UNSIGNED16, mappable=True)
    _add_variable(d, "Statusword", STATUSWORD, od.UNSIGNED16, access="ro", mappable=True)
    _add_variable(d, "Quick stop option code", QUICK_STOP_OPTION_CODE, od.INTEGER16, default=6)
    _add_variable(d, "Modes of operation", MODES_OF_OPERATION, od.INTEGER8, mappable=True)
    _add_variable(
        d,
        "Modes of operation display",
        MODES_OF_OPERATION_DISPLAY,
        od.INTEGER8,
        access="ro",
        mappable=True,
    )
    _add_variable(
        d,
        "Position actual value",
        POSITION_ACTUAL_VALUE,
        od.INTEGER32,
        access="ro",
        mappable=True,
        unit="mdeg",
    )
    _add_variable(
        d,
        "Following error window",
        FOLLOWING_ERROR_WINDOW,
        od.UNSIGNED32,
        default=30_000,
        unit="mdeg",
    )
    _add_variable(
        d,
        "Velocity actual value",
        VELOCITY_ACTUAL_VALUE,
        od.INTEGER32,
        access="ro",
        mappable=True,
        unit="mdeg/s",
    )
    _add_variable(d, "Target position", TARGET_POSITION, od.INTEGER32, mappable=True, unit="mdeg")
    _add_variable(
        d, "Profile velocity", PROFILE_VELOCITY, od.UNSIGNED32, default=10_000, unit="mdeg/s"
    )
    _add_record(
        d,
        "Interpolation data record",
        INTERPOLATION_DATA_RECORD,
        [
            (0, "Highest sub-index supported", od.UNSIGNED8, "ro", 1, False),
            (1, "Position set-point", od.INTEGER32, "rw", 0, True),
        ],
    )
    _add_record(
        d,
        "Interpolation time period",
        INTERPOLATION_TIME_PERIOD,
        [
            (0, "Highest sub-index supported", od.UNSIGNED8, "ro", 2, False),
            (1, "Interpolation time period value", od.UNSIGNED8, "rw", 10, False),
            (2, "Interpolation time index", od.INTEGER8, "rw", -3, False),
        ],
    )
    _add_variable(d, "Target velocity", TARGET_VELOCITY, od.INTEGER32, mappable=True, unit="mdeg/s")
    # bit 0 profile position (1), bit 1 velocity (2), bit 6 interpolated position (7)
    _add_variable(
        d, "Supported drive modes", SUPPORTED_DRIVE_MODES, od.UNSIGNED32, access="ro", default=0x43
    )
