"""Benchmark: the refined (calibrated) IK path with its fallback, against the same path without it
and against the nominal arm, same run (issue 24, issue 26: calibrated single <= 10x nominal,
batch <= 10 us/pose).

For the demo's calibrated Powerball and the calibrated-like IRB 120-, KR 6- and UR5-type models of
scripts/check_ik_fallback.py: the FK poses of random configurations, then

* batch ``solve_batch`` of ``--count`` poses: with the fallback, without it (``solver.fallback =
  None``), and the nominal model's batch on its own FK poses of the same configurations;
* single pose ``solve`` of ``--single`` poses one by one (compiled kernels, after a warm-up): the
  same three.

Every figure is the minimum of ``--repeats`` runs (per pose: the run's time over its poses). The
machine (SIMD level from ``lscpu`` flags, cores) and the load average before and after are printed:
on a shared machine the claim is the same-run ratio, the absolute figure scales with the load.

    PYTHONPATH=. python scripts/bench_ik_calibrated.py [--count N] [--single S] [--repeats R]
"""

from __future__ import annotations

import argparse
import os
import platform

import numpy as np
from check_ik_fallback import NOMINAL, calibrated_models
from ik_latency import simd_level
from timing import best_of

from powerball_pin import forward_kinematics_dh, load_model
from powerball_pin.ik import IKSolver, use_compiled_kernel
from powerball_pin.model.robot_model import RobotModel

DATA = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "powerball_pin",
                    "data")


def figures(model: RobotModel, nominal: RobotModel, count: int, single: int,
            repeats: int) -> dict[str, float]:
    """The six figures of one model (us per pose)."""
    solver, nominal_solver = IKSolver(model), IKSolver(nominal)
    assert solver.fallback is not None, f"{model.name}: not on the refined path"
    q = model.random_configurations(count, np.random.default_rng(2024))
    targets = forward_kinematics_dh(model, q)
    nominal_targets = forward_kinematics_dh(nominal, q)
    solver.solve_batch(targets[:1000])  # Numba, kernels, the fallback's elimination
    nominal_solver.solve_batch(nominal_targets[:1000])
    out = {"batch": best_of(lambda: solver.solve_batch(targets), repeats) / count,
           "nominal batch": best_of(lambda: nominal_solver.solve_batch(nominal_targets),
                                    repeats) / count}
    for t, u in zip(targets[:50], nominal_targets[:50], strict=True):
        solver.solve(t)
        nominal_solver.solve(u)
    out["single"] = best_of(lambda: [solver.solve(t) for t in targets[:single]], repeats) / single
    out["nominal single"] = best_of(lambda: [nominal_solver.solve(t)
                                             for t in nominal_targets[:single]], repeats) / single
    fallback, solver.fallback = solver.fallback, None
    out["batch without"] = best_of(lambda: solver.solve_batch(targets), repeats) / count
    out["single without"] = best_of(lambda: [solver.solve(t) for t in targets[:single]],
                                    repeats) / single
    solver.fallback = fallback
    return {key: value * 1e6 for key, value in out.items()}


def main() -> None:
    """Print the figures of every model."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=20_000, help="poses of the batch")
    parser.add_argument("--single", type=int, default=500, help="poses timed one by one")
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    use_compiled_kernel(True)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, SIMD {simd_level()}, numpy "
          f"{np.__version__}; load average {os.getloadavg()[0]:.1f} at start; min of "
          f"{args.repeats} runs, us per pose")
    print(f"{'model':18} {'batch':>7} {'without':>8} {'ratio':>6} {'nominal':>8} {'single':>7} "
          f"{'without':>8} {'nominal':>8} {'x nominal':>9}")
    for label, model in calibrated_models().items():
        nominal = load_model(os.path.join(DATA, f"{NOMINAL[label]}.yaml"))
        f = figures(model, nominal, args.count, args.single, args.repeats)
        print(f"{label:18} {f['batch']:7.2f} {f['batch without']:8.2f} "
              f"{f['batch'] / f['batch without']:6.2f} {f['nominal batch']:8.2f} "
              f"{f['single']:7.1f} {f['single without']:8.1f} {f['nominal single']:8.1f} "
              f"{f['single'] / f['nominal single']:9.1f}", flush=True)
    print(f"load average {os.getloadavg()[0]:.1f} at the end (targets: batch <= 10 us/pose, "
          f"single <= 10x nominal)")


if __name__ == "__main__":
    main()
