"""Benchmark: general 6R IK by polynomial elimination against ik-geo's ``gen_six_dof``, same run.

On the same poses (FK of random configurations inside the limits), per arm (the random general
arm of ``bench_ik.py``, the arm with 16 real solutions of the tests, an IRB 120-type arm with a
wrist offset a5 = 8 cm, a random arm with Hayati betas):

* ``IKSolver.solve`` (every solution, limits, codes), ``GeneralIK.solve`` (the elimination and
  polish alone) and ``solve_batch`` (blocks of poses, vectorised) per pose, us;
* ik-geo's ``get_ik`` (one pose per call, from Python; its 2-D search returns approximate,
  "least-squares" answers); ratios ours / ik-geo for the single pose and the batch;
* solutions per pose: ours (each exact to 1e-12) and ik-geo's after Newton polish (every one of
  which is among ours, checked), and the share of poses whose generating configuration each found;
* the one-off cost of building the solver (the closure is chosen on 8 test poses).

Each time is the minimum over ``--repeats`` runs (the machine is shared: quote the load printed).

    PYTHONPATH=. python scripts/bench_ik_general.py [--poses N] [--repeats R]
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from timing import best_of

from powerball_pin import forward_kinematics_dh, load_model
from powerball_pin.ik import IKSolver
from powerball_pin.ik.elimination import wrapped_difference
from powerball_pin.ik.refine import refine
from powerball_pin.model.robot_model import RobotModel

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # ik_peers.py (the ik-geo adapter), general_arms.py


def arms() -> list[RobotModel]:
    from general_arms import SIXTEEN_DH, dh_arm, random_general_arm

    irb = load_model(ROOT / "powerball_pin" / "data" / "abb_irb120_type.yaml")
    table = irb.dh_table()
    table[4, 2] = 0.08
    beta = random_general_arm(np.random.default_rng(12), "random_6r_beta")
    beta = beta.with_betas(np.random.default_rng(3).uniform(-0.2, 0.2, 6))
    return [random_general_arm(np.random.default_rng(5), "random_general_6r"),
            replace(dh_arm(SIXTEEN_DH), name="sixteen_solution_6r"),
            replace(irb.with_dh_table(table), name="irb120_type_a5_8cm"), beta]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    from ik_peers import IKGeo, check_conventions

    load = os.getloadavg()[0]
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}, numpy {np.__version__}, load average {load:.2f} at start")
    print(f"{'arm':22} {'build ms':>8} {'solve us':>9} {'core us':>8} {'batch us':>9} "
          f"{'ik-geo us':>9} {'ratio':>6} {'batch/geo':>9} {'ours/pose':>9} {'geo/pose':>8} "
          f"{'ours hit':>8} {'geo hit':>8}")
    for model in arms():
        start = time.perf_counter()
        solver = IKSolver(model)
        general = solver.general_ik()
        build = time.perf_counter() - start
        q = model.random_configurations(args.poses, np.random.default_rng(0))
        targets = forward_kinematics_dh(model, q)
        single = best_of(lambda s=solver, t=targets: [s.solve(x) for x in t], args.repeats)
        core = best_of(lambda g=general, t=targets: [g.solve(x) for x in t], args.repeats)
        batch = best_of(lambda s=solver, t=targets: s.solve_batch(t), args.repeats)
        geo = IKGeo(model)
        check_conventions(geo, model)
        rotations = [(t[:3, :3] @ geo.chain.rotation_tool.T).T.tolist() for t in targets]
        positions = [t[:3, 3].tolist() for t in targets]
        peer = best_of(lambda r=rotations, p=positions, g=geo: [
            g.robot.get_ik(a, b) for a, b in zip(r, p, strict=True)], args.repeats)
        ours_count = geo_count = ours_hit = geo_hit = 0
        for configuration, target, rotation, position in zip(
                q, targets, rotations, positions, strict=True):
            found = general.solve(target)[0]
            ours_count += len(found)
            ours_hit += bool(len(found)) and wrapped_difference(
                found, configuration).max(axis=1).min() < 1e-8
            answers = geo.robot.get_ik(rotation, position)
            if not answers:
                continue
            polished = refine(general.kinematics, target[None],
                              np.array([x for x, _ in answers]), 1e-13, 1e-13, 30)
            distinct: list[np.ndarray] = []
            for x in polished.q[polished.converged]:
                if not any(wrapped_difference(x, y).max() < 1e-6 for y in distinct):
                    distinct.append(x)
                    assert wrapped_difference(found, x).max(axis=1).min() < 1e-6
            geo_count += len(distinct)
            geo_hit += bool(distinct) and wrapped_difference(
                np.array(distinct), configuration).max(axis=1).min() < 1e-6
        n = args.poses
        print(f"{model.name:22} {build * 1e3:8.0f} {single / n * 1e6:9.0f} {core / n * 1e6:8.0f} "
              f"{batch / n * 1e6:9.0f} {peer / n * 1e6:9.0f} {single / peer:6.2f} "
              f"{batch / peer:9.2f} {ours_count / n:9.2f} {geo_count / n:8.2f} "
              f"{ours_hit / n:8.0%} {geo_hit / n:8.0%}")
    print(f"load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
