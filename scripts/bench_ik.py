"""Benchmark: IK of every geometry class vs ik-geo and py-opw-kinematics, calibrated vs nominal.

All in this process, on the same poses (FK of random configurations inside the limits):

* per arm (Powerball, IRB 120-type, KR 6-type, UR5, UR10, a random general 6R arm): the single-pose
  call ``IKSolver.solve`` (every branch with topology codes and limit flags; the Powerball's
  compiled kernel, after its warm-up) and ``solve(T).solutions`` (the eight ``IKSolution`` objects
  built), the batch ``solve_batch`` (us per pose), against ik-geo's bare ``get_ik`` (one pose per
  call, from Python, on prebuilt rotation and position lists) and, for the OPW arms,
  py-opw-kinematics' bare ``inverse`` on a prebuilt
  ``RigidTransform`` (its own call, the fair baseline; the adapter of tests/ik_peers.py also
  builds the transform from a matrix through SciPy, most of its time) and ``batch_inverse``;
  ratios ours / peer;
* calibrated-like Powerball, IRB 120-type and UR5 (2 mm / 0.3 deg random perturbation, refined
  path) against their nominal analytic path: single pose (and with the ``IKSolution`` objects
  built) and batch, with the issue's targets for the Powerball (at most 10x, at most 10 us per
  pose);
* the Powerball kernel: compiled and interpreted, alone and in ``solve``; Numba's start-up (import
  and first call, in a fresh process); the batch of ``--big`` poses against the 0.25 us target;
  agreement of compiled, interpreted and batch answers; the Powerball batch per pose against N
  (``--sizes``, 1k to 1M), compiled and NumPy;
* issue 31: the same Powerball poses through the OPW subproblem kernel's compiled batch, against
  the Powerball kernel's batch of this run (scripts/compare_closed_forms.py: CPU times, accuracy);
* the subproblem closed-form kernel of the other OPW arms and the UR arms: alone (compiled and
  interpreted), its single-pose wrapper ``solve_pose`` and its batch ``solve_poses``, against
  py-opw-kinematics' ``inverse``.

* first, latency and reading cost (:mod:`ik_latency`): max/median over ``--latency-calls``
  consecutive calls in fresh processes, and single-pose IK with every solution read against the
  bare kernel.

Each figure is the minimum over ``--repeats`` runs (the machine is shared: quote the load and the
SIMD level printed).

    python scripts/bench_ik.py [--count N] [--single M] [--repeats R]
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np
from ik_latency import reading_cost, simd_level
from ik_latency import report as latency_report
from timing import best_of

from powerball_pin import forward_kinematics_dh, load_model
from powerball_pin.ik import IKSolver
from powerball_pin.ik.kernel_choice import use_compiled_kernel
from powerball_pin.ik.nominal_equations import constants_array, pose_branches
from powerball_pin.model.robot_model import DHJoint, RobotModel

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(
    0, str(ROOT / "tests")
)  # the peer adapters, conventions checked by FK (tests/ik_peers.py)

ARMS = (
    "powerball_lwa4p",
    "abb_irb120_type",
    "kuka_kr6_type",
    "ur5_standard_dh",
    "ur10_standard_dh",
)


CALIBRATED = ("schunk_powerball_lwa4p", "abb_irb120_type", "ur5")
"""The arms also timed calibrated-like (the Powerball first: its figures meet the issue's targets).
"""


def general_arm() -> RobotModel:
    rng = np.random.default_rng(5)
    joints = tuple(
        DHJoint(
            f"joint_{i + 1}",
            rng.uniform(-np.pi, np.pi),
            rng.uniform(-0.3, 0.3),
            rng.uniform(0.05, 0.4),
            rng.uniform(-np.pi, np.pi),
            -np.pi,
            np.pi,
            1.0,
        )
        for i in range(6)
    )
    return RobotModel("random_general_6r", joints)


def calibrated_like(model: RobotModel, seed: int = 1) -> RobotModel:
    rng = np.random.default_rng(seed)
    table = model.dh_table()
    table[:, 1:3] += rng.normal(0.0, 0.002, (6, 2))
    table[:, [0, 3]] += rng.normal(0.0, np.radians(0.3), (6, 2))
    return model.with_dh_table(table)


def per_pose(function, items, repeats: int) -> float:
    """Best-of-repeats time of ``function(item)`` over all items, per item (seconds)."""
    return best_of(lambda: [function(item) for item in items], repeats) / len(items)


def peers(model: RobotModel):
    found = {}
    try:
        from ik_peers import IKGeo, PyOPW, check_conventions
    except ImportError:  # the test extra is not installed
        return found
    try:
        geo = IKGeo(model)
        check_conventions(geo, model)
        found["ik-geo"] = geo
    except ImportError:
        pass
    try:
        opw = PyOPW(model)
        check_conventions(opw, model)
        found["py-opw"] = opw
    except (ImportError, KeyError):
        pass
    return found


def kernel_start_up() -> tuple[float, float]:
    """Numba's import and the compiled kernel's first call (machine code cached), fresh process."""
    code = (
        "import time; t0 = time.perf_counter(); import numba; t1 = time.perf_counter()\n"
        "import numpy as np; from powerball_pin.ik.nominal_kernel import pose_branches\n"
        "pose_branches(np.zeros(40), np.eye(4).reshape(16), 0, np.zeros(6), False, False, False,"
        " np.empty(48), np.empty(8, dtype=np.int64), np.zeros(57), 1, 0)\n"
        "print(t1 - t0, time.perf_counter() - t1)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=ROOT)
    first, second = (float(x) for x in out.stdout.split())
    return first, second


def _page_faults() -> float:
    """Minor page faults of this process so far (NaN where ``resource`` is missing)."""
    try:
        import resource
    except ImportError:
        return float("nan")
    return float(resource.getrusage(resource.RUSAGE_SELF).ru_minflt)


def batch_scaling(model: RobotModel, sizes: list[int], repeats: int) -> str:
    """The Powerball batch per pose against N: compiled and NumPy on the same poses, their ratio.

    Each figure is the minimum of at least ``repeats`` runs (more for small N: about 2 M poses
    solved per figure, at least 3 runs). Also the page faults per compiled call (the fresh result
    memory: a few hundred when the kernel gives it huge pages, thousands when it cannot).
    """
    solver = IKSolver(model)
    parts = []
    for size in sizes:
        q = model.random_configurations(size, np.random.default_rng(3))
        targets = forward_kinematics_dh(model, q)
        runs = max(3, repeats, 2_000_000 // size)
        times = {}
        for compiled in (True, False):
            use_compiled_kernel(compiled)
            solver.solve_batch(targets[:16])
            before = _page_faults()
            times[compiled] = best_of(lambda targets=targets: solver.solve_batch(targets),
                                      runs) / size
            if compiled:
                faults = (_page_faults() - before) / runs
        parts.append(f"{size}: {times[True] * 1e6:.3f} / {times[False] * 1e6:.3f} "
                     f"({times[True] / times[False]:.2f}, {faults:.0f} faults/call)")
        del targets, q
    use_compiled_kernel(True)
    return "; ".join(parts)


def closed_form_kernels(models: list[RobotModel], count: int, single_count: int,
                        repeats: int) -> None:
    """The subproblem closed-form kernel of the OPW and UR arms: alone (compiled, interpreted),
    its single-pose wrapper and its batch, against py-opw-kinematics in the same run."""
    for model in models:
        solver = IKSolver(model)
        if solver.ideal_chain is not None and solver.method == "analytic":
            print(_closed_form_row(solver, count, single_count, repeats))


def _closed_form_row(solver: IKSolver, count: int, single_count: int, repeats: int) -> str:
    from powerball_pin.ik import closed_form_equations as equations
    from powerball_pin.ik.closed_form import solve_pose, solve_poses
    from powerball_pin.ik.closed_form_kernel import pose_branches as compiled

    model, constants, chain = solver.model, solver.scalar_constants, solver.ideal_chain
    assert constants is not None and chain is not None
    q = model.random_configurations(count, np.random.default_rng(0))
    targets = forward_kinematics_dh(model, q)
    flat = [np.ascontiguousarray(t).reshape(16) for t in targets[:single_count]]
    listed = [t.tolist() for t in flat]
    rows = [t.tolist() for t in targets[:single_count]]
    out, flags, zeros = np.empty(48), np.empty(8, dtype=np.int64), np.zeros(6)
    out_list, flags_list, c_list = [0.0] * 48, [0] * 8, constants.values
    alone = per_pose(lambda t: compiled(constants.array, t, 0, zeros, False, False, out, flags),
                     flat, repeats)
    interpreted = per_pose(lambda t: equations.pose_branches(
        c_list, t, 0, [0.0] * 6, False, False, out_list, flags_list), listed, repeats)
    wrapper = per_pose(lambda r: solve_pose(constants, r), rows, repeats)
    batch = best_of(lambda: solve_poses(chain, targets, solver.geometry_class), repeats) / count
    row = (f"closed-form kernel {model.name:16} alone: compiled {alone * 1e6:.2f} us, "
           f"interpreted {interpreted * 1e6:.1f} us; solve_pose {wrapper * 1e6:.2f} us; "
           f"batch kernel {batch * 1e6:.2f} us/pose")
    found = peers(model)
    if "py-opw" in found:
        opw = found["py-opw"]
        raw = targets @ np.linalg.inv(opw.flange_correction)
        prebuilt = [opw.transform.from_matrix(t) for t in raw[:single_count]]
        peer = per_pose(opw.robot.inverse, prebuilt, repeats)
        row += (f"; py-opw inverse {peer * 1e6:.2f} us (solve_pose / it {wrapper / peer:.2f}, "
                f"kernel alone / it {alone / peer:.2f})")
    return row


def subproblem_powerball(solver: IKSolver, targets: np.ndarray, thesis_batch: float,
                         repeats: int) -> str:
    """Issue 31: the same poses through the OPW subproblem kernel's compiled batch (the Powerball
    is an OPW arm), against the Powerball kernel's batch of this run (``thesis_batch``, s/pose);
    scripts/compare_closed_forms.py has the accuracy and CPU-time figures."""
    from powerball_pin.ik.chain import chain_of
    from powerball_pin.ik.closed_form import scalar_chain
    from powerball_pin.ik.closed_form_kernel import batch_branches

    chain = chain_of(solver.model, "opw")
    constants = scalar_chain(chain, "opw").array
    flange = np.ascontiguousarray(solver.flange_in_base(targets, "dh_flange"))
    batch_branches(constants, flange[:16], None, False)
    batch = best_of(lambda: batch_branches(constants, flange, None, False), repeats) / len(flange)
    return (f"the same {len(flange)} Powerball poses, OPW subproblem kernel's compiled batch: "
            f"{batch * 1e6:.3f} us/pose = {batch / thesis_batch:.1f}x the Powerball kernel's "
            f"batch (issue 31's bound: 1.1x)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=20_000, help="poses of the batch figures")
    parser.add_argument("--big", type=int, default=100_000, help="poses of the Powerball batch")
    parser.add_argument("--sizes", default="1000,10000,100000,1000000",
                        help="batch sizes N of the Powerball batch against N (comma-separated)")
    parser.add_argument("--single", type=int, default=200, help="poses of the single-pose figures")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--latency-calls", type=int, default=5000,
                        help="consecutive calls of the latency figures (0: skip them)")
    args = parser.parse_args()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, "
        f"{platform.python_implementation()} "
        f"{platform.python_version()}, numpy {np.__version__}, load average {load:.2f} at start, "
        f"SIMD {simd_level()}"
    )
    if args.latency_calls:
        print(latency_report(args.latency_calls))
    print(reading_cost())
    # the figures use the compiled Powerball kernel (by default single poses run the interpreted
    # one; measured separately below)
    use_compiled_kernel(True)
    print(
        f"{'arm':20} {'method':9} {'single us':>10} {'+objects':>9} {'batch us':>9} "
        f"{'ik-geo us':>10} {'ratio':>6} {'py-opw us':>10} {'ratio':>6} {'opw batch':>10} "
        f"{'ratio':>6}"
    )
    models = [load_model(ROOT / "powerball_pin" / "data" / f"{name}.yaml") for name in ARMS] + [
        general_arm()
    ]
    nominal_figures: list[tuple[RobotModel, float, float]] = []
    for model in models:
        solver = IKSolver(model)
        general = solver.method == "search"
        count = 20 if general else args.count
        single_count = 10 if general else args.single
        q = model.random_configurations(count, np.random.default_rng(0))
        targets = forward_kinematics_dh(model, q)
        sample = list(targets[:single_count])
        repeats = 1 if general else args.repeats
        solver.solve(sample[0])  # loads the compiled kernel (not timed: see the start-up below)
        single = per_pose(solver.solve, sample, repeats)
        with_objects = per_pose(lambda t, solver=solver: solver.solve(t).solutions, sample,
                                repeats)
        batch = (
            best_of(lambda solver=solver, targets=targets: solver.solve_batch(targets), repeats)
            / count
        )
        if model.name in CALIBRATED:
            nominal_figures.append((model, single, batch))
        row = (f"{model.name:20} {solver.method:9} {single * 1e6:10.1f} "
               f"{with_objects * 1e6:9.1f} {batch * 1e6:9.2f}")
        found = peers(model)
        if "ik-geo" in found:
            geo = found["ik-geo"]  # its bare get_ik on prebuilt lists (the adapter's conversions
            # and filtering excluded: how its users call it)
            bare_inputs = [((t[:3, :3] @ geo.chain.rotation_tool.T).T.tolist(), t[:3, 3].tolist())
                           for t in sample]
            peer_time = per_pose(lambda rp, geo=geo: geo.robot.get_ik(*rp), bare_inputs,
                                 args.repeats)
            row += f" {peer_time * 1e6:10.1f} {single / peer_time:6.1f}"
        else:
            row += f" {'-':>10} {'-':>6}"
        if "py-opw" in found:
            opw = found["py-opw"]
            raw = targets @ np.linalg.inv(opw.flange_correction)
            prebuilt = [opw.transform.from_matrix(t) for t in raw[:single_count]]
            peer_time = per_pose(opw.robot.inverse, prebuilt, args.repeats)
            row += f" {peer_time * 1e6:10.1f} {single / peer_time:6.1f}"
            opw_batch = (
                best_of(
                    lambda raw=raw, opw=opw: opw.robot.batch_inverse(
                        opw.transform.from_matrix(raw)
                    ),
                    args.repeats,
                )
                / count
            )
            row += f" {opw_batch * 1e6:10.2f} {batch / opw_batch:6.1f}"
        else:
            row += f" {'-':>10} {'-':>6}"
        print(row)

    # calibrated-like arms against their nominal analytic path (the Powerball: the targets)
    from powerball_pin.compiled import numba_available

    for index, (nominal_model, single_nominal, batch_nominal) in enumerate(nominal_figures):
        calibrated = calibrated_like(nominal_model)
        solver = IKSolver(calibrated)
        q = calibrated.random_configurations(args.count, np.random.default_rng(1))
        targets = forward_kinematics_dh(calibrated, q)
        solver.solve_batch(targets[:8])  # loads (or first compiles) the refine kernel, not timed
        solver.solve(targets[0])
        sample = list(targets[:args.single])
        single = per_pose(solver.solve, sample, args.repeats)
        with_objects = per_pose(lambda t, solver=solver: solver.solve(t).solutions, sample,
                                args.repeats)
        batch = best_of(lambda solver=solver, targets=targets: solver.solve_batch(targets),
                        args.repeats) / args.count
        line = (
            f"calibrated-like {nominal_model.name} ({solver.method}, refine kernel "
            f"{'compiled' if numba_available() else 'interpreted'}): single {single * 1e6:.1f} us "
            f"(+objects {with_objects * 1e6:.1f}) = {single / single_nominal:.1f}x nominal"
        )
        if index == 0:
            line += f" (target <= 10x: {'met' if single <= 10 * single_nominal else 'NOT met'})"
        line += f", batch {batch * 1e6:.2f} us/pose = {batch / batch_nominal:.1f}x nominal"
        if index == 0:
            line += f" (target <= 10 us: {'met' if batch <= 10e-6 else 'NOT met'})"
        print(line)

    # the Powerball kernel: compiled and interpreted, start-up, the big batch, agreement
    from powerball_pin.ik.nominal_kernel import pose_branches as compiled

    nominal = models[0]
    kernel_solver = IKSolver(nominal)
    q = nominal.random_configurations(args.big, np.random.default_rng(2))
    targets = forward_kinematics_dh(nominal, q)
    sample = list(targets[:args.single])
    constants = constants_array(kernel_solver.constants, *nominal.joint_limits())
    listed = constants.tolist()
    out, flags = np.empty(48), np.empty(8, dtype=np.int64)
    out_list, flags_list = [0.0] * 48, [0] * 8
    zeros = np.zeros(6)
    flat = [t.reshape(16) for t in sample]
    rows = [t.tolist() for t in flat]
    scratch, scratch_list = np.zeros(57), [0.0] * 57
    kernel_compiled = per_pose(lambda t: compiled(constants, t, 0, zeros, False, False, False, out,
                                                  flags, scratch, 1, 0), flat, args.repeats)
    kernel_interpreted = per_pose(lambda t: pose_branches(listed, t, 0, [0.0] * 6, False, False,
                                                          False, out_list, flags_list,
                                                          scratch_list, 1, 0),
                                  rows, args.repeats)
    compiled_solve = per_pose(kernel_solver.solve, sample, args.repeats)
    use_compiled_kernel(False)  # the NumPy batch (before: the min of it and the compiled one)
    numpy_batch = best_of(lambda: kernel_solver.solve_batch(targets), args.repeats) / args.big
    interpreted_solve = per_pose(kernel_solver.solve, sample, args.repeats)
    interpreted_objects = per_pose(lambda t: kernel_solver.solve(t).solutions, sample,
                                   args.repeats)
    interpreted = [kernel_solver.solve(t) for t in sample]
    numpy_result = kernel_solver.solve_batch(targets[:args.single])
    use_compiled_kernel(True)
    fast = [kernel_solver.solve(t) for t in sample]
    same = all(a.to_dict() == b.to_dict() for a, b in zip(fast, interpreted, strict=True))
    big = best_of(lambda: kernel_solver.solve_batch(targets), args.repeats) / args.big
    batch_result = kernel_solver.solve_batch(targets[:args.single])
    difference = max(
        float(np.abs(s.q - batch_result.q[i, kernel_solver.topologies.index(s.topology)]).max())
        for i, r in enumerate(fast) for s in r.all_solutions
    )
    numpy_difference = float(np.abs(batch_result.q - numpy_result.q).max())
    numba_import, first_call = kernel_start_up()
    print(
        f"Powerball kernel alone: compiled {kernel_compiled * 1e6:.2f} us, interpreted "
        f"{kernel_interpreted * 1e6:.2f} us; solve() compiled {compiled_solve * 1e6:.2f} us, "
        f"interpreted {interpreted_solve * 1e6:.2f} us (+objects {interpreted_objects * 1e6:.1f} "
        f"us); compiled answers == interpreted answers: {same}"
    )
    print(
        f"Numba start-up (fresh process): import {numba_import:.2f} s, first kernel call "
        f"{first_call:.2f} s (cached machine code); batch of {args.big} poses: compiled "
        f"{big * 1e6:.3f} us/pose (target <= 0.25: {'met' if big <= 0.25e-6 else 'NOT met'}), "
        f"NumPy {numpy_batch * 1e6:.3f} us/pose, ratio {big / numpy_batch:.2f}; max angle "
        f"difference compiled batch vs single pose {difference:.1e} rad, vs NumPy batch "
        f"{numpy_difference:.1e} rad"
    )
    print(subproblem_powerball(kernel_solver, targets, big, args.repeats))
    closed_form_kernels(models, args.count, args.single, args.repeats)
    sizes = [int(size) for size in args.sizes.split(",") if size]
    if sizes:
        print("Powerball batch against N, us/pose compiled / NumPy (ratio): "
              + batch_scaling(nominal, sizes, args.repeats))
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"load average {load:.2f} at the end")


if __name__ == "__main__":
    main()
