"""Benchmark: timing of the CANopen SYNC loop against the simulated arm on the virtual bus.

Baseline (same process): a bare Python loop sleeping to the same absolute ticks.
Then the master drives the six simulated modules with a velocity command for
``--seconds`` and records; both run in this one process (master, simulation,
python-can notifiers: one GIL), so the figures are a pessimistic bound for a
real bus where the drives are hardware. Prints the sample-interval statistics
of the recorded joint log, the largest feedback gap, the CPU time per SYNC
cycle and the jitter ratio against the baseline.

    /work/venv/bin/python scripts/bench_can.py [--period 0.01] [--seconds 5]
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from powerball_pin.can.arm import Arm, ArmConfig
from powerball_pin.can.simulated_arm import SimulatedArm
from powerball_pin.measurement.recording import read_joint_log
from powerball_pin.model.model_file import default_model


def baseline(period: float, seconds: float) -> np.ndarray:
    """Intervals (s) of a bare loop sleeping to absolute ticks."""
    ticks = []
    next_tick = time.monotonic()
    end = next_tick + seconds
    while next_tick < end:
        now = time.monotonic()
        if now < next_tick:
            time.sleep(next_tick - now)
        ticks.append(time.monotonic())
        next_tick += period
    return np.diff(ticks)


def stats(intervals: np.ndarray) -> str:
    ms = intervals * 1e3
    return (
        f"median {np.median(ms):.2f} ms, p99 {np.percentile(ms, 99):.2f} ms, max {ms.max():.2f} "
        "ms, "
        f"std {ms.std():.3f} ms"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--period", type=float, default=0.01, help="SYNC period (s)")
    parser.add_argument("--seconds", type=float, default=5.0)
    args = parser.parse_args()
    print(
        f"machine: {platform.machine()} {os.cpu_count()} cores, Python "
        f"{platform.python_version()}, "
        f"load average {os.getloadavg()[0]:.2f}"
    )
    base = baseline(args.period, args.seconds)
    print(f"baseline sleep loop at {args.period * 1e3:.0f} ms: {stats(base)}")

    model = default_model()
    channel = f"bench-{time.monotonic_ns()}"
    config = ArmConfig(
        interface="virtual",
        channel=channel,
        sync_period_s=args.period,
        feedback_limit_s=0.5,
        heartbeat_timeout_s=1.0,
        consumer_heartbeat_ms=1000,
        sync_loss_timeout_ms=1000,
    )
    with (
        tempfile.TemporaryDirectory() as tmp,
        SimulatedArm(channel=channel) as sim,
        Arm(model, config) as arm,
    ):
        path = Path(tmp) / "joints.csv"
        arm.enable()
        arm.start_recording(path)
        cpu0, wall0, syncs0 = time.process_time(), time.monotonic(), sim.drive(3).sync_count
        arm.command_velocities(np.full(6, 0.05))
        arm.wait(args.seconds)
        arm.hold()
        cpu, wall, syncs = (
            time.process_time() - cpu0,
            time.monotonic() - wall0,
            sim.drive(3).sync_count - syncs0,
        )
        summary = arm.stop_recording()
        log = read_joint_log(path)
    intervals = np.diff(log.timestamps_ns) * 1e-9
    print(
        f"CAN SYNC loop at {args.period * 1e3:.0f} ms (master + 6 simulated drives in one "
        "process): "
        f"{stats(intervals)}"
    )
    print(f"  {summary}")
    print(
        f"  CPU per SYNC cycle (master + simulation): {cpu / max(syncs, 1) * 1e3:.2f} ms "
        f"({cpu / wall * 100:.0f} % of one core)"
    )
    print(
        "  jitter ratio (std of intervals, CAN / baseline): "
        f"{intervals.std() / max(base.std(), 1e-9):.1f}"
    )


if __name__ == "__main__":
    main()
