"""Benchmark: vectorised batch IK against a per-pose loop of the same closed-form method.

All in this process, on the same poses (FK of random configurations inside
the limits of the nominal Powerball): prints poses per second for
``solve_ik_batch`` (all eight branches, validation and limit flags included)
and for a Python loop over the poses of the scalar kernel and of the full
single-pose API, their ratios, the single-pose call time (also with every
solution's angles and the lazily formatted ``dropped`` reasons read), and checks
that the batch and the loop agree.

    python scripts/bench_ik.py [--count N] [--repeats R]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numpy as np
from timing import best_of

from powerball_pin import default_model, forward_kinematics_dh
from powerball_pin.ik import IKSolver
from powerball_pin.ik.analytic import solve_branches


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=100_000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    model = default_model()
    solver = IKSolver(model)
    q_true = model.random_configurations(args.count, np.random.default_rng(0))
    targets = forward_kinematics_dh(model, q_true)

    batch_time = best_of(lambda: solver.solve_batch(targets), args.repeats)
    rows = [t.tolist() for t in targets]
    constants = solver._constants  # the per-geometry constants IKSolver.solve passes to the scalar kernel

    def kernel_loop():
        return [solve_branches(constants, pose_rows) for pose_rows in rows]

    kernel_time = best_of(kernel_loop, 1)
    api_time = best_of(lambda: [solver.solve(t, respect_limits=False) for t in targets], 1)

    # agreement: batch against the scalar loop, every branch
    batch = solver.solve_batch(targets)
    loop_q = np.array([qs for qs, _, _ in kernel_loop()])
    difference = np.abs(np.remainder(batch.q - loop_q + np.pi, 2 * np.pi) - np.pi).max()

    # single-pose call time: median and best of 20 repeats of 200 calls on different poses
    sample = targets[:200]
    previous = q_true[:200] + 0.01
    single, single_previous, single_read = [], [], []
    for _ in range(20):
        start = time.perf_counter()
        for t in sample:
            solver.solve(t)
        single.append((time.perf_counter() - start) / len(sample))
        start = time.perf_counter()
        for t, p in zip(sample, previous, strict=True):
            solver.solve(t, previous=p)
        single_previous.append((time.perf_counter() - start) / len(sample))
        start = time.perf_counter()
        for t in sample:
            result = solver.solve(t)
            _ = [solution.q[0] for solution in result.all_solutions], result.dropped
        single_read.append((time.perf_counter() - start) / len(sample))
    kernel_single = best_of(lambda: [solve_branches(constants, r) for r in rows[:200]], 20) / 200

    n = args.count
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, {platform.python_implementation()} "
          f"{platform.python_version()}, numpy {np.__version__}, load average {load:.2f}")
    print(f"poses: {n} (nominal Powerball, random configurations inside the limits), 8 branches each")
    print(f"batch solve_ik_batch:        {n / batch_time:12,.0f} poses/s  {batch_time / n * 1e6:7.3f} us/pose "
          f"(best of {args.repeats})")
    print(f"loop of the scalar kernel:   {n / kernel_time:12,.0f} poses/s  {kernel_time / n * 1e6:7.3f} us/pose")
    print(f"loop of IKSolver.solve:      {n / api_time:12,.0f} poses/s  {api_time / n * 1e6:7.3f} us/pose")
    print(f"ratio batch / kernel loop:   {kernel_time / batch_time:.1f}x")
    print(f"ratio batch / solve loop:    {api_time / batch_time:.1f}x")
    print(f"single pose IKSolver.solve(T):           median {statistics.median(single) * 1e6:6.1f} us, "
          f"best {min(single) * 1e6:6.1f} us")
    print(f"single pose IKSolver.solve(T, previous): median {statistics.median(single_previous) * 1e6:6.1f} us, "
          f"best {min(single_previous) * 1e6:6.1f} us")
    print(f"single pose solve(T), q and dropped read: median {statistics.median(single_read) * 1e6:6.1f} us, "
          f"best {min(single_read) * 1e6:6.1f} us")
    print(f"single pose scalar kernel only:          best {kernel_single * 1e6:6.1f} us")
    print(f"batch vs loop max angle difference: {difference:.2e} rad; all valid: {bool(batch.valid.all())}")
    print(f"targets: batch <= 1 us/pose: {'met' if batch_time / n <= 1e-6 else 'NOT met'}; "
          f"single < 30 us: {'met' if statistics.median(single) < 30e-6 else 'NOT met'}")


if __name__ == "__main__":
    main()
