"""The CANopen master against the simulated arm on python-can's virtual bus.

Every test uses its own virtual channel (no cross-talk). Timing assertions are
safety bounds, not speed measurements: a quick stop must reach the drives
within the watchdog limit plus a scheduling tolerance (0.2 s plus twice the
worst thread wake-up delay measured during the test, :mod:`can_timing`),
measured from the host times the simulation records when it injects a fault
and when each drive changes state. Nothing asserts how many SYNC cycles a busy
machine manages: recordings are checked for integrity (every row is what the
drives sampled at that SYNC, every SYNC is a row or counted incomplete).
"""

from __future__ import annotations

import _thread
import dataclasses
import itertools
import math
import time

import numpy as np
import pytest
from can_timing import RELAXED, SchedulingProbe, When, wait_until

from powerball_pin import default_model
from powerball_pin.can.arm import Arm, ArmConfig, CommandClampedWarning
from powerball_pin.can.cia402 import DriveState
from powerball_pin.can.drive import DriveError
from powerball_pin.can.simulated_arm import SimulatedArm
from powerball_pin.can.watchdog import SafetyStopError
from powerball_pin.measurement.recording import read_joint_log
from powerball_pin.motion.sequences import calibration_sequence

NODES = (3, 4, 5, 6, 7, 8)
# feedback limit in the fault tests: above the scheduling stalls of a loaded 2-core machine
FAULT_LIMIT_S = 0.5
STOP_WAIT_S = 30.0  # bounds only a broken run: the stop times are asserted from recorded times
QUANTUM_RAD = math.radians(1e-3)  # positions travel as INTEGER32 milli-degrees
STOPPED = (
    DriveState.QUICK_STOP_ACTIVE,
    DriveState.SWITCH_ON_DISABLED,
    DriveState.READY_TO_SWITCH_ON,
    DriveState.FAULT,
    DriveState.SWITCHED_ON,
)
_channels = itertools.count()


def fast_model(velocity_deg_s: float = 180.0):
    """The nominal Powerball with faster velocity limits, so test sequences take seconds."""
    model = default_model()
    joints = tuple(
        dataclasses.replace(j, velocity=math.radians(velocity_deg_s)) for j in model.joints
    )
    return dataclasses.replace(model, joints=joints)


@pytest.fixture
def channel(request):
    return f"pytest-{request.node.name}-{next(_channels)}-{time.monotonic_ns()}"


def config(channel: str, **kwargs) -> ArmConfig:
    return ArmConfig(interface="virtual", channel=channel, **{**RELAXED, **kwargs})


def fault_config(channel: str, **kwargs) -> ArmConfig:
    """Watchdog settings of the fault tests (feedback limit FAULT_LIMIT_S; the timeouts a test
    does not test relaxed)."""
    return ArmConfig(
        interface="virtual", channel=channel,
        **{**RELAXED, "feedback_limit_s": FAULT_LIMIT_S, **kwargs},
    )


def all_stopped(sim: SimulatedArm, skip: tuple[int, ...] = ()):
    """A condition for :func:`wait_until`: no drive (but ``skip``) is operation enabled."""
    return lambda: all(state is not DriveState.OPERATION_ENABLED
                       for node, state in sim.states().items() if node not in skip)


def assert_none_enabled(sim: SimulatedArm, skip: tuple[int, ...] = ()) -> None:
    states = {node: state for node, state in sim.states().items() if node not in skip}
    assert all(state is not DriveState.OPERATION_ENABLED for state in states.values()), states


def stop_time(sim: SimulatedArm, node: int, after: float) -> float:
    moment = sim.drive(node).first_time_in(STOPPED, after)
    assert moment is not None, (
        f"node {node} never left operation enabled: {sim.drive(node).state_history}"
    )
    return moment


def test_start_up_configures_heartbeats_sync_and_pdos(channel):
    model = fast_model()
    with SimulatedArm(channel=channel) as sim, Arm(model, config(channel)) as arm:
        status = arm.status()
        assert [line.node_id for line in status] == list(NODES)
        assert all(line.nmt_state == "operational" for line in status)
        assert all(line.drive_state == "switch on disabled" for line in status)
        for node in NODES:
            drive = sim.drive(node).node
            assert drive.nmt.state == "OPERATIONAL"
            assert drive.sdo[0x1017].raw == 100
            assert (
                drive.sdo[0x1016][1].raw == (1 << 16) | RELAXED["consumer_heartbeat_ms"]
            )  # consumes the master's (node 1) heartbeat
            assert drive.sdo[0x60C2][1].raw == 10 and drive.sdo[0x60C2][2].raw == -3
            assert drive.sdo[0x6060].raw == 7
            assert drive.sdo[0x200E].raw == RELAXED["sync_loss_timeout_ms"]  # written, never 0
            assert [v.index for v in drive.tpdo[1].map] == [0x6041, 0x6064] and drive.tpdo[
                1
            ].trans_type == 1
            assert [(v.index, v.subindex) for v in drive.rpdo[2].map] == [(0x60C1, 1)]
            assert drive.rpdo[1].trans_type == 255
        assert "operational" in str(status[0])


def test_missing_node_and_disabled_sync_loss_timeout_are_refused(channel):
    model = fast_model()
    with SimulatedArm(channel=channel, node_ids=NODES[:5]):
        with pytest.raises(DriveError, match=r"no boot-up message from node\(s\) \[8\]"):
            with Arm(model, config(channel, boot_timeout_s=3.0)):
                pass
    with SimulatedArm(channel=channel + "b") as sim:
        sim.drive(6).node.sdo[0x200E].raw = 0  # switched off on the drive: the master must refuse
        with pytest.raises(DriveError, match="node 6: SYNC-loss timeout 0x200E is switched off"):
            with Arm(model, config(channel + "b", sync_loss_timeout_ms=None)):
                pass
        assert_none_enabled(sim)


def test_calibration_sequence_end_to_end_recording_matches_the_commanded_profile(channel, tmp_path):
    model = fast_model(180.0)
    amplitudes = np.radians([12.0, -10.0, 10.0, 15.0, 10.0, 15.0])
    sequence = calibration_sequence(model, amplitudes=amplitudes, dwell=0.15, velocity_scale=0.8)
    assert sequence.duration < 6.0
    path = tmp_path / "joints.csv"
    tau = 0.02
    with (
        SimulatedArm(channel=channel, time_constant_s=tau, record_truth=True) as sim,
        Arm(model, config(channel)) as arm,
    ):
        arm.enable()
        summary = arm.run_trajectory(sequence, record=path)
        assert arm.safety_event is None
    assert all(
        state is DriveState.READY_TO_SWITCH_ON for state in sim.states().values()
    )  # disabled at exit
    log = read_joint_log(path)
    assert summary.samples == len(log) and summary.path == path and len(log) > 20
    assert np.all(np.diff(log.timestamps_ns) > 0)
    assert (
        summary.largest_sample_gap_s < RELAXED["feedback_limit_s"]
    )  # else the watchdog had stopped the arm
    assert set(summary.largest_feedback_gap_s) == set(NODES)
    # integrity: every row is what the six drives sampled at that SYNC (the simulation's own
    # record, stamped with the SYNC's bus time), and every SYNC sent while recording is a row or
    # is counted incomplete -- however busy the machine
    truth_ns = np.array([stamp for stamp, _ in sim.truth], dtype=np.int64)
    truth_q = np.array([q for _, q in sim.truth])
    # a row's stamp is taken just before its SYNC goes on the bus: its SYNC is the first after it
    sync_of_row = np.searchsorted(truth_ns, log.timestamps_ns)
    assert sync_of_row.max() < len(truth_ns) and np.all(np.diff(sync_of_row) > 0)  # one per row
    np.testing.assert_allclose(log.q, truth_q[sync_of_row], rtol=0, atol=QUANTUM_RAD)
    # SYNCs sent while recording: at least those between the first and the last row, at most all
    during = int(np.sum((truth_ns >= log.timestamps_ns[0]) & (truth_ns <= log.timestamps_ns[-1])))
    assert during <= len(log) + summary.incomplete_cycles <= len(truth_ns), (
        len(log), summary.incomplete_cycles, during, len(truth_ns))
    t = (log.timestamps_ns - summary.trajectory_start_ns) * 1e-9
    q_cmd, dq_cmd = sequence.sample(t)
    # first-order lag plus up to two SYNC periods of transport: |error| <= v (tau + 2 dt) +
    # quantisation, for 98 % of the samples; a stalled control loop (the largest gap between rows)
    # pauses the set-points, which then catch up at the limits
    speed = np.max(np.abs(dq_cmd), axis=0)
    error = np.abs(log.q - q_cmd)
    stall = max(0.0, summary.largest_sample_gap_s - 0.01)
    assert np.all(np.percentile(error, 98, axis=0) <= speed * (tau + 0.02 + stall) + 1e-3), (
        error.max(axis=0),
        speed,
        stall,
    )
    # and the lag is real: the recorded motion trails the command
    moving = np.abs(dq_cmd[:, 0]) > 0.5 * np.abs(dq_cmd[:, 0]).max()
    assert np.mean(np.abs(log.q[moving, 0] - q_cmd[moving, 0])) > 1e-3
    # each joint went to its amplitude, never beyond it, and came back; it reached it during the
    # dwell (within the lag) unless a stall ate the dwell (the set-points are played in time, a
    # late cycle cannot command a faster move: the shortfall is at most the speed times the stall)
    for joint in range(6):
        extreme = log.q[np.argmax(np.abs(log.q[:, joint])), joint]
        assert abs(extreme) <= abs(amplitudes[joint]) + math.radians(0.2)
        assert abs(extreme - amplitudes[joint]) <= math.radians(0.2) + speed[joint] * stall, (
            joint, extreme, stall)
    np.testing.assert_allclose(log.q[-1], 0.0, atol=math.radians(0.2))
    # recorded velocities are the drives' 0x606C feedback at the same SYNC: the first-order lag's
    # (s - x) / tau, consistent with the recorded positions (central differences over +-5 rows)
    span = t[10:] - t[:-10]
    regular = span < 0.15  # 10 rows in about 0.1 s: no stall inside the difference
    dq_numeric = (log.q[10:, 3] - log.q[:-10, 3]) / span
    assert regular.sum() > 20 or summary.largest_sample_gap_s > 0.05  # a quiet run is regular
    if regular.sum() > 20:
        assert np.corrcoef(dq_numeric[regular], log.dq[5:-5, 3][regular])[0, 1] > 0.9


def test_velocity_commands_are_integrated_into_setpoints(channel):
    model = fast_model()
    with SimulatedArm(channel=channel) as sim, Arm(model, config(channel)) as arm:
        arm.enable()
        dq = np.array([0.2, -0.1, 0.0, 0.3, 0.0, -0.25])
        start = time.monotonic()
        arm.command_velocities(dq)
        arm.wait(0.4)
        arm.hold()
        elapsed = time.monotonic() - start
        q_set = settled_setpoint(arm)
        # q_set = dq * (sum of the SYNC periods integrated): one common integration time for every
        # joint, unless a stalled loop made the limiter shape a catch-up (counted as clamped)
        integrated_s = q_set / np.where(dq == 0.0, np.inf, dq)
        moving = dq != 0.0
        np.testing.assert_array_equal(q_set[~moving], 0.0)
        common = integrated_s[0]
        if arm.clamped_setpoints == 0:
            np.testing.assert_allclose(q_set, dq * common, rtol=0, atol=1e-12)
        # never more than the elapsed time (each period's dt is capped at 3 SYNC periods, so stalls
        # lose time, never add it)
        assert np.all(integrated_s[moving] > 0.0)
        assert np.all(integrated_s[moving] <= elapsed + 0.03), (integrated_s, elapsed)
        close = math.radians(0.05)
        assert wait_until(lambda: np.allclose(sim.positions(), q_set, atol=close, rtol=0),
                          STOP_WAIT_S)
        # the master's feedback agrees once its bus thread has caught up with the queued frames
        assert wait_until(lambda: np.allclose(arm.positions(), q_set, atol=close, rtol=0),
                          STOP_WAIT_S)


def test_commands_are_clamped_to_the_model_limits_with_a_warning(channel):
    model = fast_model(90.0)
    v_max = math.radians(90.0)
    with SimulatedArm(channel=channel) as sim, Arm(model, config(channel)) as arm:
        arm.enable()
        with pytest.warns(
            CommandClampedWarning, match="joint_2: velocity command 5.0000 rad/s clamped"
        ):
            arm.command_velocities([0, 5.0, 0, 0, 0, 0])
        start = time.monotonic()
        arm.wait(0.3)
        arm.hold()
        elapsed = time.monotonic() - start
        moved = settled_setpoint(arm)[1]
        # moved, at most at the clamped speed (5 rad/s would be 1.5 rad); a busy machine's stalls
        # only lose time
        assert 0.0 < moved <= v_max * (elapsed + 0.03), (moved, elapsed)
        upper_6 = model.joints[5].upper
        with pytest.warns(
            CommandClampedWarning, match="joint_6: position target 4.0000 rad clamped"
        ):
            arm.move_to([0, arm.setpoint[1], 0, 0, 0, 4.0], velocity_scale=1.0, settle_s=0.15)
        assert arm.setpoint[5] == pytest.approx(upper_6)
        assert wait_until(lambda: abs(sim.positions()[5] - upper_6) < math.radians(0.1),
                          STOP_WAIT_S)
        assert sim.positions()[5] <= upper_6 + 1e-4


def settled_setpoint(arm: Arm) -> np.ndarray:
    """The set-point once the hold has brought it to rest (two reads 50 ms apart agree)."""
    previous = arm.setpoint.copy()
    for _ in range(600):
        time.sleep(0.05)
        current = arm.setpoint.copy()
        if np.array_equal(current, previous):
            return current
        previous = current
    raise AssertionError("the set-point never came to rest after hold()")


def _moving(arm: Arm) -> None:
    arm.enable()
    arm.command_velocities([0.1, 0.1, -0.1, 0.1, 0.1, 0.1])
    arm.wait(0.1)


def test_silent_node_triggers_quick_stop_within_the_limit(channel):
    with SimulatedArm(channel=channel) as sim, SchedulingProbe() as probe:
        with (
            pytest.raises(SafetyStopError) as stopped,
            Arm(fast_model(), fault_config(channel)) as arm,
        ):
            probe.arm = arm
            _moving(arm)
            injected = sim.stop_responding(5)
            # the user's code is busy: the watchdog thread alone must stop the drives
            assert wait_until(all_stopped(sim, skip=(5,)), STOP_WAIT_S, step_s=0.05)
            arm.wait(0.1)
        event = stopped.value.event
        assert event.kind in ("stale feedback", "heartbeat lost") and event.node_id == 5
        assert "node 5" in str(stopped.value)
        for node in NODES:
            if node != 5:
                assert stop_time(sim, node, injected) - injected <= (
                    FAULT_LIMIT_S + probe.tolerance_s()
                ), str(probe)
        assert_none_enabled(sim, skip=(5,))


def test_a_failing_watchdog_check_stops_the_arm(channel, monkeypatch):
    """A watchdog that cannot check (a bug, a bus error) must quick-stop, not die silently."""
    with SimulatedArm(channel=channel) as sim:
        with (
            pytest.raises(SafetyStopError) as stopped,
            Arm(fast_model(), fault_config(channel)) as arm,
        ):
            _moving(arm)

            def broken(now):
                raise OSError("bus read failed")

            monkeypatch.setattr(arm.feedback_watchdog, "check", broken)
            assert wait_until(all_stopped(sim), STOP_WAIT_S, step_s=0.05)
            arm.wait(0.1)
        assert stopped.value.event.kind == "exception"
        assert "watchdog check failed" in str(stopped.value) and "bus read failed" in str(
            stopped.value
        )


def test_delayed_feedback_triggers_quick_stop_within_the_limit(channel):
    with SimulatedArm(channel=channel) as sim, SchedulingProbe() as probe:
        with (
            pytest.raises(SafetyStopError) as stopped,
            Arm(fast_model(), fault_config(channel)) as arm,
        ):
            probe.arm = arm
            _moving(arm)
            injected = sim.delay_feedback(7, 3.0)
            # the user's code is busy: the watchdog thread alone must stop the drives
            assert wait_until(all_stopped(sim), STOP_WAIT_S, step_s=0.05)
            arm.wait(0.1)
        event = stopped.value.event
        assert event.kind == "stale feedback" and event.node_id == 7, event
        assert "position feedback is" in event.message and "limit 500 ms" in event.message
        tolerance = probe.tolerance_s()
        assert event.time_monotonic - injected <= FAULT_LIMIT_S + tolerance, str(probe)
        for node in NODES:
            assert stop_time(sim, node, injected) - injected <= FAULT_LIMIT_S + tolerance
        assert_none_enabled(sim)


def test_emcy_stops_motion_and_reports_node_and_code(channel):
    with SimulatedArm(channel=channel) as sim, SchedulingProbe() as probe:
        with (
            pytest.raises(SafetyStopError) as stopped,
            Arm(fast_model(), fault_config(channel)) as arm,
        ):
            probe.arm = arm
            _moving(arm)
            injected = sim.send_emcy(4, code=0x4310)
            # the user's code is busy: the bus thread alone must stop the drives
            assert wait_until(all_stopped(sim), STOP_WAIT_S, step_s=0.05)
            arm.wait(0.1)
        event = stopped.value.event
        assert event.kind == "emcy" and event.node_id == 4 and event.emcy_code == 0x4310
        assert "EMCY from node 4: code 0x4310 (excess temperature drive)" in event.message
        for node in NODES:
            assert stop_time(sim, node, injected) - injected <= probe.tolerance_s(), str(probe)
            assert sim.drive(node).state is DriveState.QUICK_STOP_ACTIVE
        assert arm.emcy_log[0][:2] == (4, 0x4310)


@pytest.mark.parametrize("with_emcy", [True, False])
def test_drive_fault_state_stops_all_drives(channel, with_emcy):
    with SimulatedArm(channel=channel) as sim, SchedulingProbe() as probe:
        with (
            pytest.raises(SafetyStopError) as stopped,
            Arm(fast_model(), fault_config(channel)) as arm,
        ):
            probe.arm = arm
            _moving(arm)
            injected = sim.drop_to_fault(6, code=0x2310, send_emcy=with_emcy)
            # the user's code is busy: the bus thread alone must stop the drives
            assert wait_until(all_stopped(sim), STOP_WAIT_S, step_s=0.05)
            arm.wait(0.1)
        event = stopped.value.event
        assert event.node_id == 6
        if with_emcy:
            assert event.kind in ("emcy", "drive fault")
        else:  # found from the statusword in the TPDO alone
            assert (
                event.kind == "drive fault"
                and "'fault'" in event.message
                and "statusword 0x" in event.message
            )
        for node in NODES:  # the next SYNC's TPDO (or the EMCY) carries it: one period more
            assert stop_time(sim, node, injected) - injected <= 0.01 + probe.tolerance_s(), (
                str(probe)
            )
        assert sim.drive(6).state is DriveState.FAULT
        assert_none_enabled(sim)


def test_lost_master_heartbeat_faults_the_drives_and_stops_the_arm(channel):
    consumer_s = 1.0  # the drives' consumer heartbeat time under test
    with SimulatedArm(channel=channel) as sim, SchedulingProbe() as probe:
        with (
            pytest.raises(SafetyStopError) as stopped,
            Arm(fast_model(), fault_config(channel, consumer_heartbeat_ms=1000)) as arm,
        ):
            probe.arm = arm
            _moving(arm)
            arm._heartbeat_task.stop()  # the master "dies" but keeps sending SYNC
            injected = time.monotonic()
            assert wait_until(all_stopped(sim), STOP_WAIT_S, step_s=0.05)
            arm.wait(0.1)
        event = stopped.value.event
        assert event.kind in ("emcy", "drive fault")
        assert any(code == 0x8130 for _, code, _, _ in arm.emcy_log)
        for node in NODES:
            # from the last heartbeat sent (at most one master period before) to the fault
            assert stop_time(sim, node, injected) - injected <= consumer_s + probe.tolerance_s(), (
                str(probe)
            )
        assert_none_enabled(sim)


def test_keyboard_interrupt_mid_run_leaves_no_node_enabled_and_a_readable_recording(
    channel, tmp_path
):
    model = fast_model(90.0)
    sequence = calibration_sequence(
        model, amplitudes=np.radians([30.0] * 6), dwell=0.2, velocity_scale=1.0
    )
    path = tmp_path / "interrupted.csv"
    fired: list[int] = []

    def interrupt() -> None:
        fired.append(time.time_ns())
        _thread.interrupt_main()

    with SimulatedArm(channel=channel) as sim, SchedulingProbe() as probe:
        with pytest.raises(KeyboardInterrupt), Arm(model, config(channel)) as arm:
            probe.arm = arm
            arm.enable()
            started = time.time_ns()
            # Ctrl-C mid-run: once 20 rows are recorded and joint 1 is 5 deg out, however long
            # a busy host took to get there (left at the block's end, it cannot fire later)
            moving = When(lambda: arm.recorder.samples >= 20
                          and abs(arm.setpoint[0]) > math.radians(5.0), interrupt)
            with moving:
                arm.run_trajectory(sequence, record=path)
        interrupted = time.time_ns()
        assert_none_enabled(sim)
        assert all(state is DriveState.QUICK_STOP_ACTIVE for state in sim.states().values())
        assert arm.safety_event.kind == "interrupt"
    log = read_joint_log(path)
    # rows of the SYNCs before the interrupt: at most one per 10 ms period since the start (a busy
    # machine sends fewer, never more)
    assert 2 <= len(log) <= (fired[0] - started) * 1e-9 / 0.01 + 2
    assert started < log.timestamps_ns[0] and log.timestamps_ns[-1] < interrupted
    # the recording ends at the interruption: the main thread stops the run when it next runs
    assert (fired[0] - log.timestamps_ns[-1]) * 1e-9 < 0.5 + probe.tolerance_s(), str(probe)
    assert np.max(np.abs(log.q[:, 0])) > math.radians(1.0)  # it was moving


def test_exception_inside_the_context_manager_quick_stops(channel):
    with SimulatedArm(channel=channel) as sim:
        with pytest.raises(ZeroDivisionError), Arm(fast_model(), config(channel)) as arm:
            _moving(arm)
            _ = 1 / 0
        assert (
            arm.safety_event.kind == "exception" and "ZeroDivisionError" in arm.safety_event.message
        )
        assert all(state is DriveState.QUICK_STOP_ACTIVE for state in sim.states().values())
        # re-enabling after acknowledging: the drives leave quick stop through disable voltage
        with Arm(fast_model(), config(channel)) as arm:
            arm.enable()
            assert all(state is DriveState.OPERATION_ENABLED for state in sim.states().values())
        assert_none_enabled(sim)


def test_heartbeat_monitor_reports_a_node_lost_while_idle(channel):
    timeout_s = 1.0  # the master's heartbeat timeout under test
    with (
        SimulatedArm(channel=channel) as sim,
        Arm(fast_model(), fault_config(channel, heartbeat_timeout_s=timeout_s)) as arm,
        SchedulingProbe() as probe,
    ):
        probe.arm = arm
        injected = sim.stop_responding(
            4
        )  # drives not enabled: no SYNC, no feedback watchdog, only heartbeats
        assert wait_until(lambda: arm.safety_event is not None, STOP_WAIT_S)
        event = arm.safety_event
        assert event is not None and event.kind == "heartbeat lost" and event.node_id == 4
        assert "node 4: no heartbeat" in event.message
        assert (
            event.time_monotonic - injected <= timeout_s + 0.1 + probe.tolerance_s()
        ), str(probe)  # timeout + one heartbeat period
        with pytest.raises(SafetyStopError, match="node 4"):
            arm.enable()
