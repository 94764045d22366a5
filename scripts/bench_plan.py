"""Benchmark of campaign planning: 30 poses from 20,000 candidates for about 40 parameters.

The problem: the nominal Powerball, terms geometry, beta, compliance, 5 markers (41 free
parameters, 15 rows per pose). Timed, the minimum of ``--repeats`` runs each:

* ``plan_campaign`` as ``powerball plan`` runs it (candidates, Jacobian, identifiability, greedy,
  exchange passes within the default 5 s budget, the figures of the plan and of both random draws);
* its parts: the identification problem, the greedy selection (``time_budget_s=0``);
* the baseline in the same run: the same greedy choice with every candidate's ``log det(I + A_c
  M^-1 A_c^T)`` recomputed from scratch at each step (a Cholesky factor of M^-1, the products
  ``A_c L`` and numpy's batched ``slogdet``) instead of the Woodbury updates; it prints how many of
  the poses agree (near-ties late in the greedy can go either way with the rounding of the
  updates) and both ``log det``.

Prints the machine (SIMD flags of ``lscpu``, ``uptime`` load): the figures of a busy machine are
upper bounds. ``python scripts/bench_plan.py [--repeats 3]``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from powerball_pin import default_model
from powerball_pin.planning.campaign import PlanOptions, plan_campaign
from powerball_pin.planning.candidates import sample_candidates
from powerball_pin.planning.design import identification_problem
from powerball_pin.planning.optimal_design import REGULARISATION, d_optimal_design

TERMS = ("geometry", "beta", "compliance")


def best_of(function, repeats: int) -> tuple[float, float]:
    """(minimum wall time, minimum CPU time of this process) of ``repeats`` runs, seconds: on a
    busy machine the CPU time is the figure that says what the code costs."""
    walls, cpus = [], []
    for _ in range(repeats):
        wall, cpu = time.perf_counter(), time.process_time()
        function()
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    return min(walls), min(cpus)


def naive_greedy(rows: np.ndarray, count: int) -> list[int]:
    """Greedy D-optimal choice recomputing every candidate's gain from scratch at each step."""
    candidates, r, p = rows.shape
    information = REGULARISATION * np.eye(p)
    chosen: list[int] = []
    for _ in range(count):
        factor = np.linalg.cholesky(np.linalg.inv(information))
        projected = (rows.reshape(-1, p) @ factor).reshape(candidates, r, p)
        gains = np.linalg.slogdet(np.eye(r) + projected @ projected.transpose(0, 2, 1))[1]
        gains[chosen] = -np.inf
        best = int(np.argmax(gains))
        chosen.append(best)
        information = information + rows[best].T @ rows[best]
    return chosen


def machine() -> str:
    flags = ""
    try:
        text = subprocess.run(["lscpu"], capture_output=True, text=True, check=False).stdout
        line = next((x for x in text.splitlines() if x.startswith("Flags")), "")
        flags = " ".join(f for f in ("sse4_2", "avx", "avx2", "avx512f") if f in line.split())
        model = next((x.split(":", 1)[1].strip() for x in text.splitlines()
                      if x.startswith("Model name")), "")
    except OSError:
        model = ""
    load = " ".join(f"{v:.2f}" for v in os.getloadavg())
    return f"{model}; SIMD {flags or 'unknown'}; {os.cpu_count()} cores; load {load}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    model = default_model()
    options = PlanOptions(markers=5, terms=TERMS, candidates=20_000)
    print(f"machine: {machine()}")
    with threadpool_limits(limits=1):
        rng = np.random.default_rng(0)
        q = sample_candidates(model, 20_000, rng, options.offsets)
        problem = identification_problem(model, q, options.offsets,
                                         options.transform_world_to_camera, TERMS)
        rows = problem.rows
        print(f"problem: {rows.shape[0]} candidates, {rows.shape[1]} rows per pose, "
              f"{rows.shape[2]} free parameters")
        t_problem = best_of(lambda: identification_problem(
            model, q, options.offsets, options.transform_world_to_camera, TERMS), args.repeats)
        t_greedy = best_of(lambda: d_optimal_design(rows, 30, time_budget_s=0.0), args.repeats)
        baselines: list[list[int]] = []
        t_naive = best_of(lambda: baselines.append(naive_greedy(rows, 30)), 1)
        baseline = baselines[0]
    greedy = d_optimal_design(rows, 30, time_budget_s=0.0)
    common = len(set(baseline) & set(greedy.indices.tolist()))
    block = rows[baseline].reshape(-1, rows.shape[2])
    naive_log_det = np.linalg.slogdet(REGULARISATION * np.eye(rows.shape[2]) + block.T @ block)[1]
    plans = []
    t_plan = best_of(lambda: plans.append(plan_campaign(model, 30, options)), args.repeats)
    design = plans[-1].design
    print("wall s / CPU s, minimum of the runs")
    print(f"identification problem (candidates' Jacobian, identifiability): "
          f"{t_problem[0]:6.2f} / {t_problem[1]:6.2f}")
    print(f"greedy, Woodbury updates:                {t_greedy[0]:6.2f} / {t_greedy[1]:6.2f}")
    print(f"greedy, gains recomputed (baseline, 1 run): {t_naive[0]:6.2f} / {t_naive[1]:6.2f} "
          f"(CPU x{t_naive[1] / t_greedy[1]:.1f} of the updates; {common} of 30 poses the same, "
          f"log det {naive_log_det:.4f} against {greedy.log_det_greedy:.4f})")
    print(f"plan_campaign, whole (5 s exchange budget): {t_plan[0]:6.2f} / {t_plan[1]:6.2f} "
          f"(last run: {design.passes} pass(es), {design.swaps} swap(s), log det "
          f"{design.log_det_greedy:.3f} -> {design.log_det:.3f})")
    print(f"machine after: load {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
