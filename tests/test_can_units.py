"""CAN module pieces that need no bus: units, CiA 402 state machine, object dictionary, watchdogs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from powerball_pin.can import cia402
from powerball_pin.can import object_dictionary as odx
from powerball_pin.can.arm import ArmConfig, ProfileMove
from powerball_pin.can.cia402 import DriveState
from powerball_pin.can.units import (
    millidegrees_to_radians,
    radian_to_millidegree,
    radians_to_millidegrees,
)
from powerball_pin.can.watchdog import FeedbackWatchdog, HeartbeatMonitor, describe_emcy
from powerball_pin.motion.profiles import BoundedJerkProfile


def test_millidegrees_round_trip_and_known_values():
    assert radian_to_millidegree(math.pi) == 180_000
    assert radian_to_millidegree(-math.pi / 2) == -90_000
    q = np.random.default_rng(0).uniform(-3, 3, 1000)
    back = millidegrees_to_radians(radians_to_millidegrees(q))
    assert np.max(np.abs(back - q)) <= math.radians(0.0005) + 1e-12  # half a milli-degree
    with pytest.raises(ValueError, match="non-finite"):
        radians_to_millidegrees([0.0, np.nan])
    with pytest.raises(ValueError, match="INTEGER32"):
        radians_to_millidegrees(1e5)


@pytest.mark.parametrize("state", list(DriveState))
def test_statusword_encodes_and_decodes_every_state(state):
    word = cia402.statusword_for_state(state, ip_mode_active=True)
    assert cia402.state_from_statusword(word) is state
    # manufacturer bits and warning bits do not change the decoded state
    assert cia402.state_from_statusword(word | 0xC000 | cia402.STATUS_WARNING) is state


def test_statusword_table_of_cia402():
    assert cia402.state_from_statusword(0x0250) is DriveState.SWITCH_ON_DISABLED
    assert cia402.state_from_statusword(0x0231) is DriveState.READY_TO_SWITCH_ON
    assert cia402.state_from_statusword(0x0233) is DriveState.SWITCHED_ON
    assert cia402.state_from_statusword(0x1237) is DriveState.OPERATION_ENABLED
    assert cia402.state_from_statusword(0x0217) is DriveState.QUICK_STOP_ACTIVE
    assert cia402.state_from_statusword(0x0218) is DriveState.FAULT


@pytest.mark.parametrize(
    "start",
    [
        DriveState.FAULT,
        DriveState.SWITCH_ON_DISABLED,
        DriveState.READY_TO_SWITCH_ON,
        DriveState.SWITCHED_ON,
        DriveState.QUICK_STOP_ACTIVE,
    ],
)
def test_master_enable_path_reaches_operation_enabled_on_the_device_state_machine(start):
    state, previous = start, 0
    for controlword in cia402.controlwords_to_enable(start):
        state = cia402.next_state(state, controlword, previous)
        assert state is cia402.expected_state_after(controlword)
        previous = controlword
    assert state is DriveState.OPERATION_ENABLED


def test_quick_stop_and_fault_transitions():
    enabled = DriveState.OPERATION_ENABLED
    assert cia402.next_state(enabled, cia402.QUICK_STOP) is DriveState.QUICK_STOP_ACTIVE
    # no transition 16: enable operation does not leave quick stop
    assert cia402.next_state(DriveState.QUICK_STOP_ACTIVE, 0x1F) is DriveState.QUICK_STOP_ACTIVE
    assert (
        cia402.next_state(DriveState.QUICK_STOP_ACTIVE, cia402.DISABLE_VOLTAGE)
        is DriveState.SWITCH_ON_DISABLED
    )
    # fault reset needs a rising edge of bit 7
    assert cia402.next_state(DriveState.FAULT, 0x80, previous_controlword=0x80) is DriveState.FAULT
    assert (
        cia402.next_state(DriveState.FAULT, 0x80, previous_controlword=0x00)
        is DriveState.SWITCH_ON_DISABLED
    )
    assert cia402.next_state(DriveState.FAULT, 0x0F) is DriveState.FAULT
    assert cia402.next_state(DriveState.SWITCH_ON_DISABLED, 0x0F) is DriveState.SWITCH_ON_DISABLED
    assert cia402.next_state(enabled, cia402.SHUTDOWN) is DriveState.READY_TO_SWITCH_ON
    with pytest.raises(ValueError, match="fault reaction active"):
        cia402.controlwords_to_enable(DriveState.FAULT_REACTION_ACTIVE)


def test_object_dictionary_has_the_objects_the_master_uses():
    d = odx.drive_object_dictionary(5)
    for index in (
        0x6040,
        0x6041,
        0x6060,
        0x6061,
        0x6064,
        0x606C,
        0x60C1,
        0x607A,
        0x1017,
        0x1016,
        0x1005,
        0x1006,
        0x200E,
        0x1400,
        0x1401,
        0x1600,
        0x1601,
        0x1800,
        0x1801,
        0x1A00,
        0x1A01,
    ):
        assert index in d, hex(index)
    assert d[0x1800][1].default == 0x8000_0185  # pre-defined connection set, disabled until mapped
    assert d[0x1401][1].default == 0x8000_0305
    assert d[0x6064].pdo_mappable and d[0x60C1][1].pdo_mappable
    assert d[0x200E].default > 0
    assert d[0x6502].default & 0b100_0011 == 0b100_0011  # modes 1, 2 and 7
    with pytest.raises(ValueError, match=r"1\.\.127"):
        odx.drive_object_dictionary(0)


def test_feedback_watchdog_trips_on_the_stalest_node_only_when_armed():
    watchdog = FeedbackWatchdog([3, 4, 5], limit_s=0.1)
    assert watchdog.check(100.0) is None  # disarmed
    watchdog.arm(10.0)
    for node in (3, 4, 5):
        watchdog.feed(node, 10.05)
    assert watchdog.check(10.14) is None
    watchdog.feed(3, 10.14)
    watchdog.feed(5, 10.14)
    event = watchdog.check(10.16)
    assert event is not None and event.node_id == 4 and event.kind == "stale feedback"
    assert "node 4" in event.message and "110 ms" in event.message
    watchdog.disarm()
    assert watchdog.check(20.0) is None
    watchdog.arm(30.0)  # a node that never answers trips limit_s after arming
    assert watchdog.check(30.09) is None
    assert watchdog.check(30.11) is not None
    with pytest.raises(ValueError):
        FeedbackWatchdog([3], 0.0)


def test_heartbeat_monitor_timeout_state_and_boot_up():
    monitor = HeartbeatMonitor([3, 4], timeout_s=0.3)
    monitor.beat(3, 0, 1.0)
    assert monitor.wait_for_boot_ups(0.01) == [4]
    monitor.beat(4, 0, 1.0)
    assert monitor.wait_for_boot_ups(0.01) == []
    monitor.beat(3, 0x85, 1.1)  # toggle bit masked
    monitor.beat(4, 5, 1.1)
    monitor.arm(1.1, expected_state=5)
    assert monitor.check(1.2) is None
    monitor.beat(3, 5, 1.35)
    event = monitor.check(1.45)
    assert event is not None and event.node_id == 4 and event.kind == "heartbeat lost"
    monitor.beat(4, 127, 1.45)
    event = monitor.check(1.46)
    assert event.kind == "nmt state" and event.node_id == 4 and "127" in event.message


def test_emcy_descriptions():
    assert describe_emcy(0x8611) == "following error"
    assert describe_emcy(0x4210) == "temperature"
    assert describe_emcy(0x8130) == "life guard or heartbeat error"


def test_profile_move_follows_eq_5_1_and_the_velocity_limits():
    q0, q1 = np.zeros(6), np.array([0.5, -0.2, 0.0, 0.1, 0.3, -0.4])
    limits = np.full(6, 1.0)
    move = ProfileMove(q0, q1, limits)
    assert move.duration == pytest.approx(1.0)  # T = 2 |R| / v for the 0.5 rad joint
    t = np.linspace(0, move.duration, 201)
    q, dq = move.sample(t)
    law = BoundedJerkProfile(0.5, 1.0)
    np.testing.assert_allclose(q[:, 0], law.position(t), atol=1e-12)
    np.testing.assert_allclose(q[-1], q1, atol=1e-12)
    assert np.all(np.abs(dq) <= limits + 1e-12)


def test_arm_config_rejects_unsafe_settings():
    with pytest.raises(ValueError, match="never be switched off"):
        ArmConfig(sync_loss_timeout_ms=0)
    with pytest.raises(ValueError, match="distinct"):
        ArmConfig(node_ids=(3, 3, 4, 5, 6, 7))
    with pytest.raises(ValueError, match="master node id"):
        ArmConfig(master_node_id=3)
    with pytest.raises(ValueError, match="feedback limit"):
        ArmConfig(feedback_limit_s=0.005)
