"""Latency spikes of IK in a running process (issue 26 item 1), each case in a fresh interpreter.

A fresh process builds the solver, then times ``--calls`` consecutive calls (5,000 by default) one
by one with ``time.perf_counter_ns``: single poses ``IKSolver.solve`` with every solution read
(angles, topology codes, limit flags) and small batches ``solve_ik_batch`` of 16 poses. It prints
the median, the maximum, max/median (the issue's bound: 10x), the call number of the maximum, the
maximum after call 1 (call 1 is the process's start-up: lazy imports, and on the refined path
Numba's), and whether Numba was imported. The automatic kernel choice is used (no
``use_compiled_kernel``).

    python scripts/ik_latency.py [--calls N]     (also run by scripts/bench_ik.py)
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CASES = (
    ("powerball_lwa4p", False, "single"),
    ("powerball_lwa4p", False, "batch16"),
    ("ur5", False, "single"),
    ("ur5", False, "batch16"),
    ("powerball_lwa4p", True, "single"),
    ("powerball_lwa4p", True, "batch16"),
)
"""(bundled model, calibrated-like, kind of call)."""

PROBE = """
import json, sys, time
import numpy as np
from powerball_pin import forward_kinematics_dh, load_model
from powerball_pin.ik import IKSolver, solve_ik_batch
name, calibrated, kind, calls = sys.argv[1], sys.argv[2] == "1", sys.argv[3], int(sys.argv[4])
model = load_model(name)
if calibrated:  # 2 mm / 0.3 deg random DH perturbation: the refined path with its fallback
    rng = np.random.default_rng(1)
    table = model.dh_table()
    table[:, 1:3] += rng.normal(0.0, 0.002, (6, 2))
    table[:, [0, 3]] += rng.normal(0.0, np.radians(0.3), (6, 2))
    model = model.with_dh_table(table)
solver = IKSolver(model)
size = 16 if kind == "batch16" else 1
q = model.random_configurations(calls * size, np.random.default_rng(7))
targets = forward_kinematics_dh(model, q)
times, cpu = np.empty(calls), np.empty(calls)
clock, thread = time.perf_counter_ns, time.thread_time_ns
for i in range(calls):
    if size == 1:
        start, start_cpu = clock(), thread()
        result = solver.solve(targets[i])
        read = [(s.q, s.topology, s.within_limits) for s in result.all_solutions]
    else:
        start, start_cpu = clock(), thread()
        result = solve_ik_batch(model, targets[16 * i:16 * i + 16])
        read = (result.q, result.valid, result.within_limits)
    times[i], cpu[i] = clock() - start, thread() - start_cpu
print(json.dumps({"times": times.tolist(), "cpu": cpu.tolist(), "numba": "numba" in sys.modules}))
"""


def simd_level() -> str:
    """The widest x86 SIMD extensions of this machine (``lscpu`` flags), or the machine name."""
    try:
        flags = set(subprocess.run(["lscpu"], capture_output=True, text=True, check=True
                                   ).stdout.split())
    except (OSError, subprocess.CalledProcessError):
        return platform.machine()
    found = [name for name in ("sse4_2", "avx", "avx2", "fma", "avx512f") if name in flags]
    return "+".join(found) or platform.machine()


def measure(name: str, calibrated: bool, kind: str, calls: int) -> dict:
    """The call times (ns) of one case in a fresh interpreter, and whether Numba was imported."""
    done = subprocess.run([sys.executable, "-c", PROBE, name, "1" if calibrated else "0", kind,
                           str(calls)], capture_output=True, text=True, check=True, cwd=ROOT)
    return json.loads(done.stdout.splitlines()[-1])


def report(calls: int) -> str:
    """One line per case: median, max, max/median, where, max after call 1, Numba imported."""
    import numpy as np

    lines = [f"latency over {calls} consecutive calls, fresh process each (automatic kernel "
             f"choice): median, max, max/median (bound 10x), call of the max; then after call 1 "
             f"(the start-up), wall clock and this thread's CPU time (preemption by other "
             f"processes excluded)"]
    for name, calibrated, kind in CASES:
        found = measure(name, calibrated, kind, calls)
        label = f"{name}{' calibrated' if calibrated else ''} {kind}"
        line = [f"  {label:34}"]
        for clock in ("times", "cpu"):
            times = np.array(found[clock]) / 1e3
            median, rest = float(np.median(times)), times[1:]
            if clock == "times":
                line.append(f"median {median:7.1f} us max {times.max():10.1f} us "
                            f"({times.max() / median:8.1f}x, call {int(times.argmax()) + 1});")
            line.append(f"{'wall' if clock == 'times' else 'cpu'} after 1: median {median:7.1f} "
                        f"max {rest.max():8.1f} us ({rest.max() / median:5.1f}x, call "
                        f"{int(rest.argmax()) + 2});")
        lines.append(" ".join(line) + f" numba {found['numba']}")
    return "\n".join(lines)


def reading_cost(repeats: int = 15, count: int = 200) -> str:
    """Single-pose IK with every solution read (angles, topology codes, limit flags: from the
    ``IKSolution`` objects, and from the array views ``all_q``, ``all_topologies``,
    ``all_within_limits``) against the bare kernel of the same arm (interpreted, the default),
    interleaved rounds, min of ``repeats`` (issue 26 item 2: within 2x), for the Powerball, an
    OPW arm (IRB 120-type) and the UR arms. The times are this thread's CPU time (the other
    processes of a busy machine excluded; the ratios in wall-clock time follow in brackets)."""
    lines = [_reading_row(name, repeats, count)
             for name in ("powerball_lwa4p", "abb_irb120", "ur5", "ur10")]
    return ("single pose, every solution read (interpreted kernels, CPU time, min of "
            f"{repeats} interleaved rounds of {count} poses):\n" + "\n".join(lines))


def _reading_row(name: str, repeats: int, count: int) -> str:
    import time

    import numpy as np

    from powerball_pin import forward_kinematics_dh, load_model
    from powerball_pin.ik import IKSolver
    from powerball_pin.ik import closed_form_equations as subproblem
    from powerball_pin.ik.nominal_equations import constants_array, pose_branches

    model = load_model(name)
    solver = IKSolver(model)
    targets = list(forward_kinematics_dh(
        model, model.random_configurations(count, np.random.default_rng(5))))
    rows = [t.reshape(16).tolist() for t in targets]
    out, flags, scratch = [0.0] * 48, [0] * 8, [0.0] * 57
    if solver.constants is not None and solver.kernel_array is not None:  # Powerball kernel
        listed = constants_array(solver.constants, *model.joint_limits()).tolist()

        def bare(r: list[float]) -> object:
            return pose_branches(listed, r, 0, [0.0] * 6, False, False, False, out, flags,
                                 scratch, 1, 0)
    else:
        assert solver.scalar_constants is not None
        values = solver.scalar_constants.values

        def bare(r: list[float]) -> object:
            return subproblem.pose_branches(values, r, 0, [0.0] * 6, False, False, out, flags)

    def read(t: np.ndarray) -> object:
        return [(s.q, s.topology, s.within_limits) for s in solver.solve(t).all_solutions]

    def views(t: np.ndarray) -> object:
        result = solver.solve(t)
        return result.all_q, result.all_topologies, result.all_within_limits

    cases = {"bare kernel": (bare, rows), "solve": (solver.solve, targets),
             "solve + read all": (read, targets), "solve + arrays": (views, targets)}
    best = dict.fromkeys(cases, np.inf)
    wall = dict.fromkeys(cases, np.inf)
    for _ in range(repeats):
        for label, (function, items) in cases.items():
            start, start_cpu = time.perf_counter(), time.thread_time()
            for item in items:
                function(item)
            best[label] = min(best[label], (time.thread_time() - start_cpu) / count)
            wall[label] = min(wall[label], (time.perf_counter() - start) / count)
    kernel, kernel_wall = best["bare kernel"], wall["bare kernel"]
    return (f"  {name:16} bare kernel {kernel * 1e6:6.1f} us, solve {best['solve'] * 1e6:6.1f} us, "
            f"solve + read all {best['solve + read all'] * 1e6:6.1f} us = "
            f"{best['solve + read all'] / kernel:.2f}x the bare kernel "
            f"({wall['solve + read all'] / kernel_wall:.2f}x wall); array views "
            f"{best['solve + arrays'] * 1e6:6.1f} us = {best['solve + arrays'] / kernel:.2f}x "
            f"({wall['solve + arrays'] / kernel_wall:.2f}x wall)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=5000)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"load average {load:.2f} at start, SIMD {simd_level()}")
    print(reading_cost())
    print(report(parser.parse_args().calls))


if __name__ == "__main__":
    main()
