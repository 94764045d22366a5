"""Check: the refined path's fallback on calibrated models (issue 24), 100,000 configurations each.

For the demo's calibrated Powerball (tests/data/demo_calibrated_model.yaml, written by
``powerball demo``) and calibrated-like IRB 120-, KR 6- and UR5-type models (every DH value moved
within +-2 mm / +-0.3 deg, :func:`powerball_pin.model.perturbation.perturbed_model`, and Hayati
betas of 1-2 mrad on the parallel axes, as a calibration finds them): FK of random configurations
inside the limits, ``solve_batch`` on the poses, then per model

* poses with no solution (must be 0) and poses whose producing configuration is missing, split by
  the smallest singular value of the Jacobian there (must be 0 above 1e-6);
* the fallback's rates (poses repaired, branches found by continuation, poses searched along the
  wrist family and the extra solutions found there, poses sent to the elimination and the branches
  and extras it found) and the batch time per pose with and without the fallback
  (the same poses, min of ``--repeats``; the machine is shared: the load is printed);
* single-pose ``solve`` with and without the fallback against the nominal model's on ``--single``
  of the poses (the target: calibrated <= 10x nominal; batch <= 10 us/pose).

    PYTHONPATH=. python scripts/check_ik_fallback.py [--count N] [--repeats R]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np
from timing import best_of

from powerball_pin import forward_kinematics_dh, load_model
from powerball_pin.ik import IKSolver, use_compiled_kernel
from powerball_pin.ik.elimination import wrapped_difference
from powerball_pin.model.perturbation import perturbed_model
from powerball_pin.model.robot_model import RobotModel

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "powerball_pin" / "data"


NOMINAL = {"demo (Powerball)": "powerball_lwa4p", "abb_irb120_type": "abb_irb120_type",
           "kuka_kr6_type": "kuka_kr6_type", "ur5_standard_dh": "ur5_standard_dh"}


def calibrated_models() -> dict[str, RobotModel]:
    """The four calibrated models (fixed seeds)."""
    demo = load_model(ROOT / "tests" / "data" / "demo_calibrated_model.yaml")
    models = {"demo (Powerball)": demo}
    for name, betas in (("abb_irb120_type", (0, 1.5e-3, 0, 0, 0, 0)),
                        ("kuka_kr6_type", (0, -1.2e-3, 0, 0, 0, 0)),
                        ("ur5_standard_dh", (0, 1.0e-3, -1.5e-3, 0, 0, 0))):
        nominal = load_model(DATA / f"{name}.yaml")
        models[name] = perturbed_model(nominal, np.random.default_rng(24)).with_betas(betas)
    return models


def check(label: str, model: RobotModel, nominal: RobotModel, count: int, single_count: int,
          repeats: int) -> None:
    """Print the figures of one model."""
    solver = IKSolver(model)
    assert solver.fallback is not None, f"{label}: not on the refined path ({solver.method})"
    rng = np.random.default_rng(2024)
    q = model.random_configurations(count, rng)
    targets = forward_kinematics_dh(model, q)
    solver.solve_batch(targets[:1000])  # loads the kernels, builds the elimination
    before = dict(solver.fallback.statistics)
    batch = solver.solve_batch(targets)
    stats = {k: solver.fallback.statistics[k] - before[k] for k in before}
    frames, pose = solver.kinematics.frames(q)
    sigma = np.linalg.svd(solver.kinematics.jacobian(frames, pose[:, :3, 3]),
                          compute_uv=False)[:, -1]
    found = (batch.valid & (wrapped_difference(batch.q, q[:, None]).max(axis=2) < 1e-7)).any(1)
    error = np.abs(forward_kinematics_dh(model, batch.q[batch.valid])
                   - np.repeat(targets, batch.q.shape[1], axis=0)[batch.valid.reshape(-1)]).max()
    with_fallback = best_of(lambda: solver.solve_batch(targets), repeats) / count * 1e6
    fallback, solver.fallback = solver.fallback, None
    without = best_of(lambda: solver.solve_batch(targets), repeats) / count * 1e6
    bare = solver.solve_batch(targets)
    solver.fallback = fallback
    bare_found = (bare.valid & (wrapped_difference(bare.q, q[:, None]).max(axis=2) < 1e-7)).any(1)
    print(f"{label}: {count} poses; no solution {int((~batch.valid.any(1)).sum())} "
          f"(without the fallback {int((~bare.valid.any(1)).sum())}); producing configuration "
          f"missing {int((~found).sum())}, with sigma_min > 1e-6: "
          f"{int((~found & (sigma > 1e-6)).sum())} (without the fallback "
          f"{int((~bare_found).sum())}, {int((~bare_found & (sigma > 1e-6)).sum())}); "
          f"largest FK error of a solution {error:.1e}")
    missing = np.flatnonzero(~found & (sigma > 1e-6))
    counts = [len(x[0]) for x in solver.general_ik().solve_many(
        solver.flange_in_base(targets[missing], "dh_flange"))] if missing.size else []
    print(f"  of the missing with sigma_min > 1e-6, {sum(c > 8 for c in counts)} have more than 8 "
          f"solutions (elimination); poses with extra solutions (slots 8-15): "
          f"{int(batch.valid[:, 8:].any(axis=1).sum())}, most in one pose "
          f"{int(batch.valid.sum(axis=1).max())}")
    print(f"  fallback: repaired poses {stats['repaired_poses'] / count:.2%}, branches by "
          f"continuation {stats['continued']}; wrist-family search on {stats['family_poses']} "
          f"poses ({stats['family_poses'] / count:.2%}), extras found {stats['family_extras']}; "
          f"poses to the elimination {stats['eliminated_poses']} "
          f"({stats['eliminated_poses'] / count:.3%}), branches by elimination "
          f"{stats['eliminated']}, extras {stats['eliminated_extras']}")
    print(f"  batch {with_fallback:.2f} us/pose with the fallback, {without:.2f} without "
          f"(ratio {with_fallback / without:.2f}; target <= 10 us/pose: "
          f"{'met' if with_fallback <= 10 else 'NOT met'})")
    single(solver, nominal, targets[:single_count], repeats)


def single(solver: IKSolver, nominal: RobotModel, targets: np.ndarray, repeats: int) -> None:
    """Single-pose ``solve`` of the calibrated model (with and without the fallback) against the
    nominal model's on the same poses (after a warm-up; target: calibrated <= 10x nominal)."""
    nominal_solver = IKSolver(nominal)
    use_compiled_kernel(True)
    for t in targets[:50]:
        nominal_solver.solve(t)
        solver.solve(t)
    nominal_time = best_of(lambda: [nominal_solver.solve(t) for t in targets], repeats)
    with_fallback = best_of(lambda: [solver.solve(t) for t in targets], repeats)
    fallback, solver.fallback = solver.fallback, None
    without = best_of(lambda: [solver.solve(t) for t in targets], repeats)
    solver.fallback = fallback
    n = len(targets)
    print(f"  single pose {with_fallback / n * 1e6:.1f} us with the fallback, "
          f"{without / n * 1e6:.1f} without, nominal {nominal_time / n * 1e6:.1f} us: "
          f"{with_fallback / nominal_time:.1f}x nominal (target <= 10x: "
          f"{'met' if with_fallback <= 10 * nominal_time else 'NOT met'})")


def main() -> None:
    """Run the check on every model."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=100_000)
    parser.add_argument("--single", type=int, default=2000, help="poses timed one by one")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f}")
    for label, model in calibrated_models().items():
        check(label, model, load_model(DATA / f"{NOMINAL[label]}.yaml"), args.count, args.single,
              args.repeats)
    print(f"load average {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
