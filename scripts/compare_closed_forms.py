"""Issue 31's last item measured: an OPW arm (``--arm``: the Powerball, IRB 120, KR 6) solved by the
thesis kernel generalised to the OPW offsets (:mod:`powerball_pin.ik.opw_geometry`) and by the OPW
subproblem kernel, on the same poses, in one process.

For ``--count`` poses (FK of random configurations inside the limits, 100,000 by default) it
prints, for both closed forms:

* the compiled batch (``nominal_kernel.batch_branches``: two passes around a vectorised
  ``numpy.arctan2``; ``closed_form_kernel.batch_branches``: the subproblem kernel looped over the
  poses inside Numba), us/pose as the minimum of ``--repeats`` runs in wall-clock time and in this
  thread's CPU time (the CPU time excludes the other processes of a busy machine), and their ratio;
* the compiled single-pose kernel alone (min over ``--repeats`` rounds of ``--single`` poses);
* the libm calls each form makes per pose (counted from the equations, printed for the reader);
* agreement: the relabelling between the two forms' branch indices (found on the first 200
  poses: for each thesis-form branch the subproblem branch nearest it; "j XOR 5" on the Powerball),
  valid and singular masks under it, the largest angle difference and the share of bitwise-equal
  angles;
* accuracy against an independent truth: every valid branch's flange pose by Pinocchio
  (``Kinematics.transforms_frame_to_world``, on ``--truth`` poses) and by the NumPy DH chain (all
  poses) against the target, largest entry of ``|T(q) - T_target|`` (metres for the position,
  unitless for the rotation); the subproblem form before and after the solver's Newton polish of
  its rough branches (what ``IKSolver`` runs for an OPW arm).

    python scripts/compare_closed_forms.py [--arm NAME] [--count N] [--truth M] [--repeats R]

The machine's SIMD level (``lscpu``) and load average are printed first and last.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from ik_latency import simd_level

from powerball_pin import forward_kinematics_dh, load_model
from powerball_pin.ik import IKSolver, use_compiled_kernel
from powerball_pin.ik.chain import chain_of
from powerball_pin.ik.closed_form import scalar_chain, solve_opw
from powerball_pin.ik.opw_geometry import OpwGeometry, opw_geometry
from powerball_pin.model.kinematics import Kinematics

ROOT = Path(__file__).resolve().parents[1]

LIBM_CALLS = {
    "thesis kernel": "19 atan2 (22 with a shoulder or lateral offset; one vectorised "
                     "numpy.arctan2 per block) + 9 sqrt",
    "subproblem kernel": "47 atan2 + 7 acos + 52 cos/sin + 15 sqrt, scalar libm, each on the "
                         "result of the one before (q1 -> q3 -> q2 -> R03 -> q5 -> q4 -> q6)",
}
"""What each form evaluates per pose (counted from ik/nominal_equations.py and
ik/closed_form_equations.py: 1 + 2 + 4 + 8 subproblems along the branch tree)."""


def minimum(function: Callable[[], object], repeats: int) -> tuple[float, float]:
    """(wall, thread CPU) seconds: the fastest of ``repeats`` runs of each clock."""
    wall, cpu = np.inf, np.inf
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.thread_time()
        function()
        wall = min(wall, time.perf_counter() - start)
        cpu = min(cpu, time.thread_time() - start_cpu)
    return wall, cpu


def residual(model, q: np.ndarray, valid: np.ndarray, targets: np.ndarray) -> float:
    """The largest ``|T(q) - T_target|`` entry over the valid branches (NumPy DH chain)."""
    count = targets.shape[0]
    reached = forward_kinematics_dh(model, q.reshape(-1, 6)).reshape(count, 8, 4, 4)
    return float(np.abs(reached - targets[:, None])[valid].max())


def truth_residual(kinematics: Kinematics, q: np.ndarray, valid: np.ndarray,
                   targets: np.ndarray) -> float:
    """:func:`residual` with Pinocchio's FK (the independent truth)."""
    reached = kinematics.transforms_frame_to_world(q[valid])
    return float(np.abs(reached - np.repeat(targets, valid.sum(axis=1), axis=0)).max())


def relabelling(q_thesis: np.ndarray, q_raw: np.ndarray) -> np.ndarray:
    """For each thesis-form branch k the subproblem branch nearest it (most often, on the first
    200 poses)."""
    count = min(200, q_thesis.shape[0])
    difference = np.abs(np.remainder(q_thesis[:count, :, None] - q_raw[:count, None] + np.pi,
                                     2 * np.pi) - np.pi).max(axis=3)
    nearest = difference.argmin(axis=2)  # (count, 8)
    return np.array([np.bincount(nearest[:, k], minlength=8).argmax() for k in range(8)])


def thesis_batch(geometry: OpwGeometry, constants: np.ndarray, targets: np.ndarray) -> tuple:
    """The generalised thesis kernel's compiled batch in the model's joints: (q, valid,
    singular)."""
    from powerball_pin.ik import nominal_kernel

    _, q, valid, singular, _, _ = nominal_kernel.batch_branches(constants, targets, None, False)
    return q * np.asarray(geometry.signs), valid, singular


def accuracy(model, geometry: OpwGeometry, constants: np.ndarray, chain, targets: np.ndarray,
             truth: int, label: str, relabel: np.ndarray | None = None) -> np.ndarray:
    """Agreement of the two forms on ``targets`` and their distance to the pose (NumPy DH chain on
    every pose, Pinocchio on the first ``truth``); returns the relabelling (found here unless
    given: at singular poses the nearest branch is ambiguous)."""
    q_thesis, valid_thesis, singular_thesis = thesis_batch(geometry, constants, targets)
    opw = IKSolver(model)  # the same model on the OPW path: the subproblem form + its polish
    opw.ideal_chain, opw.geometry_class = chain, "opw"
    raw = solve_opw(chain, targets)
    polished = opw.closed_form_branches(targets, None)
    if relabel is None:
        relabel = relabelling(q_thesis, raw.q)
    xor = [f" (k XOR {x})" for x in range(8) if np.array_equal(relabel, np.arange(8) ^ x)]
    print(f"{label}: thesis-form branch k = subproblem branch {relabel.tolist()}[k]"
          + "".join(xor))
    q_raw, q_polished = raw.q[:, relabel], polished.q[:, relabel]
    same_valid = np.array_equal(raw.valid[:, relabel], valid_thesis)
    differ = int((raw.singular[:, relabel] != singular_thesis).sum())
    difference = np.remainder(q_raw - q_thesis + np.pi, 2 * np.pi) - np.pi
    print(f"{label}, {targets.shape[0]} poses: valid masks equal under it: {same_valid}, "
          f"singular masks differ on {differ} of {singular_thesis.size} branches; largest angle "
          f"difference {np.abs(difference[valid_thesis]).max():.1e} rad, bitwise-equal angles "
          f"{np.mean(q_raw[valid_thesis] == q_thesis[valid_thesis]) * 100:.1f} %")
    print("  largest |T(q) - T_target| over every valid branch, NumPy DH chain: thesis "
          f"{residual(model, q_thesis, valid_thesis, targets):.1e}, subproblem raw "
          f"{residual(model, q_raw, valid_thesis, targets):.1e}, subproblem polished "
          f"{residual(model, q_polished, valid_thesis, targets):.1e}")
    kinematics, m = Kinematics(model), truth
    print(f"  the same by Pinocchio (first {m} poses): thesis "
          f"{truth_residual(kinematics, q_thesis[:m], valid_thesis[:m], targets[:m]):.1e}, "
          f"subproblem raw "
          f"{truth_residual(kinematics, q_raw[:m], valid_thesis[:m], targets[:m]):.1e}, polished "
          f"{truth_residual(kinematics, q_polished[:m], valid_thesis[:m], targets[:m]):.1e}")
    return relabel


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arm", default="powerball_lwa4p", help="a bundled OPW arm")
    parser.add_argument("--count", type=int, default=100_000)
    parser.add_argument("--truth", type=int, default=5_000, help="poses checked by Pinocchio")
    parser.add_argument("--single", type=int, default=2_000)
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, SIMD {simd_level()}, "
          f"numpy {np.__version__}, load average {os.getloadavg()[0]:.2f} at start")
    use_compiled_kernel(True)
    from powerball_pin.ik import closed_form_kernel, nominal_kernel

    model = load_model(args.arm).with_base(np.eye(4))
    geometry = opw_geometry(model)
    assert geometry is not None, f"{args.arm} is not an OPW arm in DH form"
    kernel_array = geometry.constants(*model.joint_limits())
    print(f"{args.arm}: a1 {geometry.a1} m, b {geometry.b} m, a3 {geometry.a3} m, a6 "
          f"{geometry.a6} m, joint signs {geometry.signs}")
    chain = chain_of(model, "opw")
    constants = scalar_chain(chain, "opw").array
    targets = np.ascontiguousarray(forward_kinematics_dh(
        model, model.random_configurations(args.count, np.random.default_rng(11))))

    def thesis() -> object:
        return nominal_kernel.batch_branches(kernel_array, targets, None, False)

    def subproblem() -> object:
        return closed_form_kernel.batch_branches(constants, targets, None, False)

    thesis(), subproblem()  # warm: machine code loaded, result memory touched once
    times = {"thesis kernel": minimum(thesis, args.repeats),
             "subproblem kernel": minimum(subproblem, args.repeats)}
    for name, (wall, cpu) in times.items():
        print(f"batch of {args.count} poses, {name:17}: {wall / args.count * 1e6:6.3f} us/pose "
              f"wall, {cpu / args.count * 1e6:6.3f} us/pose CPU; per pose {LIBM_CALLS[name]}")
    ratio = times["subproblem kernel"][1] / times["thesis kernel"][1]
    print(f"subproblem / thesis batch: {ratio:.1f}x (CPU time), "
          f"{times['subproblem kernel'][0] / times['thesis kernel'][0]:.1f}x (wall)")

    flat = [t.reshape(16) for t in targets[:args.single]]
    q, flags, zeros, scratch = np.empty(48), np.empty(8, dtype=np.int64), np.zeros(6), np.zeros(57)
    single = {
        "thesis kernel": minimum(lambda: [nominal_kernel.pose_branches(
            kernel_array, t, 0, zeros, False, False, False, q, flags, scratch, 1, 0)
            for t in flat], args.repeats),
        "subproblem kernel": minimum(lambda: [closed_form_kernel.pose_branches(
            constants, t, 0, zeros, False, False, q, flags) for t in flat], args.repeats),
    }
    print("single pose, compiled kernel alone (CPU): " + ", ".join(
        f"{name} {cpu / args.single * 1e6:.2f} us" for name, (_, cpu) in single.items()))

    relabel = accuracy(model, geometry, kernel_array, chain, targets, args.truth, "random poses")
    aligned = model.random_configurations(args.count // 10, np.random.default_rng(12))
    aligned[:, 4] = -model.dh_table()[4, 0]  # DH theta5 = 0: a double root of the subproblems' q5
    accuracy(model, geometry, kernel_array, chain, np.ascontiguousarray(
        forward_kinematics_dh(model, aligned)), args.truth, "aligned wrists (theta5 = 0)",
        relabel)
    print(f"load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
