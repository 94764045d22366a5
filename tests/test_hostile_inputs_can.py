"""Issue 15, CAN part: limits that cannot undo each other, out-of-limit enable, signals, bus-off,
early checks.

All on the simulated arm (python-can's virtual bus, one channel per test). The
velocity assertions use the simulation's own record of the true joint positions
at every SYNC (``record_truth``), averaged over 50 ms windows so scheduling
jitter of the host times cannot fake a speed; the failure being guarded against
was a 0 -> 25 deg jump within 60 ms (1183 deg/s against a 72 deg/s limit).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import signal
import time

import can
import numpy as np
import pytest
from can_timing import RELAXED, When, relax_cli_timeouts
from hypothesis import given, settings
from hypothesis import strategies as st

from powerball_pin import default_model
from powerball_pin.can import simulated_arm
from powerball_pin.can.arm import Arm, ArmConfig, OutOfLimitsError
from powerball_pin.can.cia402 import DriveState
from powerball_pin.can.limits import LimiterState, SetpointLimiter
from powerball_pin.can.simulated_arm import SimulatedArm
from powerball_pin.can.sync_loop import ProfileMove
from powerball_pin.cli import main
from powerball_pin.measurement.recording import read_joint_log
from powerball_pin.model.model_file import save_model

_channels = itertools.count()


@pytest.fixture
def channel(request):
    return f"hostile-{request.node.name}-{next(_channels)}-{time.monotonic_ns()}"


def model_with(lower_1_deg: float | None = None, velocity_deg_s: float = 72.0):
    """The nominal Powerball with ``velocity_deg_s`` on every joint and joint 1's lower limit moved.
    """
    model = default_model()
    joints = [dataclasses.replace(j, velocity=math.radians(velocity_deg_s)) for j in model.joints]
    if lower_1_deg is not None:
        joints[0] = dataclasses.replace(joints[0], lower=math.radians(lower_1_deg))
    return dataclasses.replace(model, joints=tuple(joints))


def window_speeds(truth: list[tuple[int, np.ndarray]], window_s: float = 0.05) -> np.ndarray:
    """Mean joint speeds (rad/s) over consecutive windows of at least ``window_s`` of the
    simulation's truth."""
    t = np.array([stamp for stamp, _ in truth]) * 1e-9
    q = np.array([positions for _, positions in truth])
    speeds, start = [], 0
    for end in range(1, len(t)):
        if t[end] - t[start] >= window_s:
            speeds.append(np.abs(q[end] - q[start]) / (t[end] - t[start]))
            start = end
    return np.array(speeds)


# --- the limiter alone -----------------------------------------------------------------------
limits = SetpointLimiter(
    lower=np.radians([-170.0, 25.0]),
    upper=np.radians([170.0, 90.0]),
    velocity=np.radians([72.0, 72.0]),
    acceleration=np.radians([1440.0, 1440.0]),
)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-10, 10), st.floats(-10, 10)), min_size=1, max_size=40),
       st.tuples(st.floats(-3, 3), st.floats(-3, 3)))
def test_every_limited_setpoint_obeys_position_velocity_and_acceleration(wishes, start):
    dt = 0.01
    state = LimiterState.at_rest(start)
    inside_before = (state.setpoint >= limits.lower) & (state.setpoint <= limits.upper)
    for wish in wishes:
        new = limits.limit(np.array(wish), state, dt)
        step = new.setpoint - state.setpoint
        assert np.all(np.abs(step) <= limits.velocity * dt * (1 + 1e-12))  # velocity: always
        # position: inside stays inside; outside never moves further out
        lo, hi = np.minimum(limits.lower, state.setpoint), np.maximum(limits.upper, state.setpoint)
        assert np.all((new.setpoint >= lo - 1e-12) & (new.setpoint <= hi + 1e-12))
        assert np.all(
            ~inside_before
            | ((new.setpoint >= limits.lower - 1e-12) & (new.setpoint <= limits.upper + 1e-12))
        )
        state = new


def test_a_wish_at_the_far_limit_is_reached_at_limited_speed_and_acceleration():
    dt = 0.01
    state = LimiterState.at_rest([0.0, math.radians(30.0)])
    path = [state]
    for _ in range(400):
        path.append(limits.limit(np.array([math.radians(170.0), math.radians(90.0)]), path[-1], dt))
    q = np.array([s.setpoint for s in path])
    v = np.diff(q, axis=0) / dt
    a = np.diff(v, axis=0) / dt
    assert np.max(np.abs(v)) <= math.radians(72.0) * (1 + 1e-9)
    assert np.max(np.abs(a)) <= math.radians(1440.0) * (1 + 1e-6)
    np.testing.assert_allclose(q[-1], np.radians([170.0, 90.0]), atol=1e-9)  # reached, not overshot
    assert np.all(q <= np.radians([170.0, 90.0]) + 1e-12)


def test_from_outside_the_limits_the_limiter_neither_yanks_back_nor_lets_it_go_further_out():
    state = LimiterState.at_rest([0.0, 0.0])  # joint 2 at 0 deg, its lower limit is 25 deg
    for _ in range(50):
        state = limits.limit(np.array([0.0, -1.0]), state, 0.01)
    assert state.setpoint[1] == 0.0


# --- the arm on the simulated bus ------------------------------------------------------------
def test_enabling_an_arm_outside_its_limits_is_refused_naming_the_joint(channel):
    model = model_with(lower_1_deg=25.0)
    with (
        SimulatedArm(channel=channel) as sim,
        Arm(model, ArmConfig(interface="virtual", channel=channel, **RELAXED)) as arm,
    ):
        with pytest.raises(
            OutOfLimitsError, match=r"joint_1 at 0.00 deg is outside its limits \[25.00"
        ):
            arm.enable()
        assert all(state is not DriveState.OPERATION_ENABLED for state in sim.states().values())
        assert all(DriveState.OPERATION_ENABLED not in [s for _, s in sim.drive(n).state_history]
                   for n in sim.node_ids)
        np.testing.assert_allclose(sim.positions(), 0.0, atol=1e-12)


def test_recovery_enable_moves_back_inside_below_the_velocity_limit(channel):
    model = model_with(lower_1_deg=25.0, velocity_deg_s=72.0)
    v_max = math.radians(72.0)
    with SimulatedArm(channel=channel, record_truth=True) as sim, \
            Arm(model, ArmConfig(interface="virtual", channel=channel, **RELAXED)) as arm:
        arm.enable(recover=True)
        arm.wait(0.2)
        q = sim.positions()
        truth = list(sim.truth)
    assert q[0] == pytest.approx(math.radians(25.0), abs=math.radians(0.3))
    speeds = window_speeds(truth)
    peak = speeds[:, 0].max()
    assert 0.1 * v_max < peak <= v_max, math.degrees(
        peak
    )  # it moved, and never faster than the limit
    assert np.all(speeds[:, 1:] < math.radians(0.5))  # the other joints stayed


def test_cli_run_sequence_with_the_pose_outside_the_model_refuses_with_one_line(
    channel, tmp_path, capsys, monkeypatch
):
    model_file = tmp_path / "fast.yaml"
    save_model(
        model_with(velocity_deg_s=180.0), model_file, "nominal limits, joint 1 within +-170 deg"
    )
    relax_cli_timeouts(monkeypatch)  # the refusal is under test, not the SDO timeouts
    capture = _Capture(monkeypatch, initial_positions=np.radians([175.0, 0, 0, 0, 0, 0]))
    record = tmp_path / "joints.csv"
    code = main(
        [
            "arm",
            "run-sequence",
            "--interface",
            "virtual",
            "--channel",
            channel,
            "--model",
            str(model_file),
            "--record",
            str(record),
            "--amplitude-scale",
            "0.1",
            "--dwell",
            "0.1",
        ]
    )
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.startswith("powerball arm: error")]
    assert (
        code == 2 and len(lines) == 1 and "joint_1 at 175.00 deg is outside its limits" in lines[0]
    ), err
    assert not record.exists()
    sim = capture.instances[0]
    assert all(
        DriveState.OPERATION_ENABLED not in [s for _, s in sim.drive(n).state_history]
        for n in sim.node_ids
    )


@pytest.mark.parametrize(
    "flag, value, message",
    [
        ("--dwell", "1e9", "--dwell must be in"),
        ("--feedback-limit", "1e9", "feedback limit"),
        ("--bitrate", "-5", "bit rate"),
        ("--velocity-scale", "3", "--velocity-scale must be in"),
        ("--sdo-timeout", "0", "SDO timeout must be 0.01..10 s"),
    ],
)
def test_out_of_range_arguments_are_refused_before_the_bus_is_touched(
    flag, value, message, capsys, monkeypatch
):
    def no_bus(*args, **kwargs):
        raise AssertionError("the bus was touched")
    monkeypatch.setattr(simulated_arm.SimulatedArm, "start", no_bus)
    code = main(
        ["arm", "run-sequence", "--interface", "virtual", "--channel", "unused", flag, value]
    )
    err = capsys.readouterr().err
    assert code == 2 and message in err and err.count("\n") == 1, err


def test_unwritable_record_path_is_refused_before_the_bus_is_touched(tmp_path, capsys, monkeypatch):
    def no_bus(*args, **kwargs):
        raise AssertionError("the bus was touched")
    monkeypatch.setattr(simulated_arm.SimulatedArm, "start", no_bus)
    code = main(["arm", "run-sequence", "--interface", "virtual", "--channel", "unused",
                 "--record", str(tmp_path / "no" / "such" / "dir" / "joints.csv")])
    err = capsys.readouterr().err
    assert code == 2 and "does not exist" in err and err.count("\n") == 1, err


class _Capture:
    """Wraps SimulatedArm so the test can inspect the simulation the CLI created."""

    def __init__(self, monkeypatch, **overrides):
        original = simulated_arm.SimulatedArm
        self.instances: list[SimulatedArm] = []

        def make(*args, **kwargs):
            sim = original(*args, **{**kwargs, **overrides})
            self.instances.append(sim)
            return sim
        monkeypatch.setattr(simulated_arm, "SimulatedArm", make)


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP])
def test_sigterm_and_sighup_quick_stop_like_ctrl_c(signum, channel, tmp_path, capsys, monkeypatch):
    relax_cli_timeouts(monkeypatch)  # the signal is under test, not the SDO timeouts
    capture = _Capture(monkeypatch)
    original_enable = Arm.enable

    def enable_then_signal(self, recover=False):
        original_enable(self, recover)
        signal.setitimer(
            signal.ITIMER_REAL, 0.3
        )  # SIGALRM -> the signal under test, in the main thread

    monkeypatch.setattr(Arm, "enable", enable_then_signal)
    previous = signal.signal(signal.SIGALRM, lambda *_: signal.raise_signal(signum))
    try:
        record = tmp_path / "joints.csv"
        code = main(
            [
                "arm",
                "run-sequence",
                "--interface",
                "virtual",
                "--channel",
                channel,
                "--feedback-limit",
                "2.0",
                "--record",
                str(record),
                "--dwell",
                "0.5",
            ]
        )
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    assert code == 128 + signum, capsys.readouterr().err
    sim = capture.instances[0]
    assert all(state is not DriveState.OPERATION_ENABLED for state in sim.states().values())
    for node in sim.node_ids:  # every drive got the quick stop, not its own timeout
        assert DriveState.QUICK_STOP_ACTIVE in [state for _, state in sim.drive(node).state_history]


def test_two_interrupts_during_close_cannot_cut_it_short(channel):
    with SimulatedArm(channel=channel) as sim:
        arm = Arm(
            model_with(velocity_deg_s=180.0),
            ArmConfig(interface="virtual", channel=channel, **RELAXED),
        )
        arm.open()
        arm.enable()
        original_disable = arm.disable

        def disable_interrupted():
            signal.raise_signal(signal.SIGINT)  # two Ctrl-C within microseconds, inside close()
            signal.raise_signal(signal.SIGINT)
            original_disable()

        arm.disable = disable_interrupted
        with pytest.raises(KeyboardInterrupt):
            arm.close()  # finishes, then delivers the interrupt
        assert arm.network.bus is None  # disconnected
        assert not arm.supervisor.expect_enabled
        assert all(state is not DriveState.OPERATION_ENABLED for state in sim.states().values())


@pytest.mark.filterwarnings(
    "ignore::pytest.PytestUnhandledThreadExceptionWarning"
)  # python-can's heartbeat
def test_bus_off_gives_one_line_exit_2_quick_stop_attempt_and_a_closed_recording(
    channel, tmp_path, capsys, monkeypatch, caplog
):
    relax_cli_timeouts(monkeypatch)  # the bus-off is under test, not the SDO timeouts
    original_enable = Arm.enable
    injections: list[When] = []

    def enable_then_bus_off(self, recover=False):
        original_enable(self, recover)
        bus = self.network.bus

        def bus_off(*args, **kwargs):
            raise can.CanOperationError("bus-off (simulated)")
        # the bus fails once 20 rows are recorded, however long a busy host took to get there
        injections.append(When(lambda: self.recorder.samples >= 20,
                               lambda: setattr(bus, "send", bus_off)).__enter__())

    monkeypatch.setattr(Arm, "enable", enable_then_bus_off)
    record = tmp_path / "joints.csv"
    try:
        code = main(["arm", "run-sequence", "--interface", "virtual", "--channel", channel,
                     "--feedback-limit", "2.0", "--record", str(record), "--dwell", "0.3"])
    finally:
        for injection in injections:
            injection.__exit__()
    assert injections and injections[0].fired_ns is not None, "the bus never failed"
    err = capsys.readouterr().err
    assert code == 2, err
    lines = [line for line in err.splitlines() if line.startswith("powerball arm: error")]
    assert len(lines) == 1 and "bus-off" in lines[0], err
    assert "Traceback" not in err
    errors = [r for r in caplog.records if r.levelname == "ERROR"]
    assert any("quick stop" in r.getMessage() for r in errors)
    assert len(errors) <= 6, [r.getMessage() for r in errors]
    assert len(read_joint_log(record)) >= 20  # the recording is closed under its name, readable
    assert not (tmp_path / "joints.csv.partial").exists()


def test_after_a_stall_the_setpoint_catches_up_without_overshooting_its_wish():
    dt = 0.01
    move = ProfileMove(
        [0.0], [0.3], velocity_limits=[math.radians(60.0)], acceleration_limits=[math.radians(1200)]
    )
    wish_path = move.sample(np.arange(0.0, move.duration + 0.5, dt))[0][
        :, 0
    ]  # a feasible move ending at 0.3 rad
    state = LimiterState.at_rest([0.0, math.radians(30.0)])
    q = []
    for k, wish in enumerate(wish_path):
        if 30 <= k < 45:
            # the loop stalled for 150 ms while the move slowed down: the wish is far ahead and
            # nearly still
            continue
        state = limits.limit(np.array([wish, math.radians(30.0)]), state, dt)
        q.append(state.setpoint[0])
    assert max(q) <= 0.3 + 1e-9 and q[-1] == pytest.approx(0.3, abs=1e-9)
    steady = LimiterState.at_rest(
        [0.0, math.radians(30.0)]
    )  # a followed trajectory is not changed at all
    for wish in wish_path:
        steady = limits.limit(np.array([wish, math.radians(30.0)]), steady, dt)
        assert steady.setpoint[0] == pytest.approx(wish, abs=1e-12)


def test_a_late_cycle_cannot_command_a_step_longer_than_one_period_at_the_velocity_limit():
    from types import SimpleNamespace

    from powerball_pin.can.sync_loop import SyncLoop, TrajectorySource

    period = 0.01
    move = ProfileMove(
        [0.0, math.radians(30.0)], [1.0, math.radians(30.0)], velocity_limits=limits.velocity
    )
    loop = SyncLoop(
        network=None,
        drives=[],
        limiter=limits,
        period_s=period,
        recorder=None,
        supervisor=SimpleNamespace(fault=None),
        on_clamp=lambda *args: None,
    )
    loop.hold_at([0.0, math.radians(30.0)])
    loop.set_source(TrajectorySource(move, start=0.0))
    now, previous = 0.0, loop.setpoint
    for dt in (
        [period] * 20 + [3 * period] * 10 + [period] * 20
    ):  # the host stalls: 30 ms between cycles
        now += dt
        setpoint = loop._next_setpoint(now, dt)
        # the drive spreads each step over its interpolation period (0x60C2 = the SYNC period)
        assert np.all(np.abs(setpoint - previous) <= limits.velocity * period * (1 + 1e-9))
        previous = setpoint


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 5), st.floats(0.05, 0.5), st.floats(0.5, 1.0), st.floats(0.05, 0.2),
       st.lists(st.floats(0.0, 0.3), min_size=20, max_size=20), st.integers(0, 2**32 - 1))
def test_a_late_host_never_drives_a_setpoint_beyond_the_commanded_path(
    joint, amplitude_scale, velocity_scale, dwell, stalls, seed
):
    """Whatever the host's lateness, every set-point stays within the range the commanded
    trajectory covers (per joint), and the set-point ends on the trajectory's end.

    Found under load: a stall at the end of a move made the wish jump several periods in one
    cycle; the limiter took that jump over one period for the wish's own speed and let the
    set-point run onto the stopped wish too fast to brake (9.68 deg after a 9 deg move).
    """
    from types import SimpleNamespace

    from powerball_pin.can.sync_loop import SyncLoop, TrajectorySource
    from powerball_pin.motion.sequences import DEFAULT_AMPLITUDES, calibration_sequence

    model = model_with(velocity_deg_s=180.0)
    amplitudes = np.where(np.arange(6) == joint, DEFAULT_AMPLITUDES * amplitude_scale, 0.0)
    sequence = calibration_sequence(model, amplitudes=amplitudes, dwell=dwell,
                                    velocity_scale=velocity_scale)
    velocity = np.array([joint.velocity for joint in model.joints])
    limiter = SetpointLimiter(lower=[j.lower for j in model.joints],
                              upper=[j.upper for j in model.joints],
                              velocity=velocity, acceleration=velocity / 0.05)
    period = 0.01
    loop = SyncLoop(network=None, drives=[], limiter=limiter, period_s=period, recorder=None,
                    supervisor=SimpleNamespace(fault=None), on_clamp=lambda *args: None)
    loop.hold_at(sequence.sample(np.array([0.0]))[0][0])
    loop.set_source(TrajectorySource(sequence, start=0.0))
    path = sequence.sample(np.arange(0.0, sequence.duration + period, 0.001))[0]
    low, high = path.min(axis=0) - 1e-9, path.max(axis=0) + 1e-9
    rng = np.random.default_rng(seed)
    now, previous = 0.0, loop.setpoint
    for _ in range(int(sequence.duration / period) + 100):
        late = stalls[int(rng.integers(len(stalls)))] if rng.random() < 0.2 else 0.0
        elapsed = period + late  # the control loop passes its measured time, capped
        now += elapsed
        setpoint = loop._next_setpoint(now, min(elapsed, 3 * period))
        assert np.all((setpoint >= low) & (setpoint <= high)), (np.degrees(setpoint), now)
        assert np.all(np.abs(setpoint - previous) <= velocity * period * (1 + 1e-9))
        previous = setpoint
    np.testing.assert_allclose(setpoint, path[-1], atol=1e-9)


def test_kill_9_mid_recording_leaves_a_readable_partial_file_never_the_finished_name(
    channel, tmp_path
):
    import subprocess
    import sys
    import warnings
    from pathlib import Path

    record = tmp_path / "joints.csv"
    partial = tmp_path / "joints.csv.partial"
    command = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "powerball_pin",
            "arm",
            "run-sequence",
            "--interface",
            "virtual",
            "--channel",
            channel,
            "--feedback-limit",
            "0.5",
            "--sdo-timeout",  # the kill is under test, not the SDO timeouts of a busy host
            "10",
            "--record",
            str(record),
            "--quiet",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        cwd=Path(__file__).parent.parent,
    )
    try:
        deadline = time.monotonic() + 120  # only bounds a broken build
        while time.monotonic() < deadline and command.poll() is None and (
                not partial.exists() or partial.stat().st_size < 5000):
            time.sleep(0.02)
        assert partial.exists(), "the recording never started"
        command.kill()
        command.wait(timeout=30)
    finally:
        if command.poll() is None:
            command.kill()
    assert not record.exists()  # a cut-off recording never looks finished
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the last row may be cut off mid-write
        log = read_joint_log(partial)
    assert len(log) > 10 and log.dq is not None


def test_held_signals_are_delivered_after_the_clean_up():
    from powerball_pin.signals import deferred_interrupts

    with pytest.raises(KeyboardInterrupt), deferred_interrupts() as pending:
        signal.raise_signal(signal.SIGINT)
        signal.raise_signal(signal.SIGINT)
        assert pending == [signal.SIGINT, signal.SIGINT]  # held: this line still runs
    with deferred_interrupts(
        deliver=False
    ) as pending:  # an exception is already on its way out: logged only
        signal.raise_signal(signal.SIGINT)
    assert pending == [signal.SIGINT]
