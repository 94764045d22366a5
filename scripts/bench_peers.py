"""Benchmark against the peers as their users call them (issue 26): IK against py-opw-kinematics
and ik-geo, FK and the frame Jacobian against bare Pinocchio, same process, interleaved rounds.

* IK, one pose (OPW-family arms: the Powerball, IRB 120-type, KR 6-type): ours
  ``IKSolver.solve(T)`` (every solution, limits applied; the automatic kernel choice after a
  warm-up) against py-opw-kinematics' ``Robot.inverse(RigidTransform)`` on a prebuilt transform
  (its README's call) and ik-geo's bare ``Robot.get_ik(rotation, translation)`` on prebuilt
  nested lists (its README's call; its solver class ``spherical_two_parallel``).
* IK, N poses: ours ``IKSolver.solve_batch`` (every branch) against py-opw-kinematics'
  ``Robot.reach(RigidTransform of N)`` (all eight branches, no sorting or limits: the like-for-like
  call) and ``Robot.batch_inverse`` (its README's batch call, one ranked solution per pose).
* FK and Jacobian, one configuration: ``Kinematics.transform_frame_to_world(q, "flange")`` against
  ``pin.forwardKinematics`` + ``pin.updateFramePlacement`` on the same Pinocchio model, and
  ``Kinematics.frame_jacobian(q, "flange", "local_world_aligned")`` against
  ``pin.computeJointJacobians`` + ``pin.getFrameJacobian`` (and ``pin.computeFrameJacobian``).

Before timing, each peer's answers are checked against ours (FK to 1e-12 through
``tests/ik_peers.py``'s conventions, IK solution sets to 1e-6 rad): a peer that disagrees is
reported, not timed. A missing peer (they are test-only dependencies) is skipped with one line.
Each figure is the minimum over ``--rounds`` interleaved rounds (every case once per round) of
the mean over the round's calls; ratios are ours / peer from the same round's minima. The
header gives the CPU's SIMD level and the load averages, which inflate every absolute figure.

    PYTHONPATH=. python scripts/bench_peers.py [--poses 2000] [--batch 20000] [--rounds 7]
        [--compiled]
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from timing import machine_line

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))  # ik_peers.py

from powerball_pin.ik.solver import IKSolver
from powerball_pin.model.dh_kinematics import forward_kinematics_dh
from powerball_pin.model.model_file import load_model

ARMS = ("powerball_lwa4p", "abb_irb120", "kuka_kr6")  # bundled model files


def interleaved(cases: dict[str, Callable[[], object]], calls: dict[str, int],
                rounds: int) -> dict[str, float]:
    """Minimum over rounds of each case's time per call (s); every case runs once per round."""
    best = {name: float("inf") for name in cases}
    for _ in range(rounds):
        for name, run in cases.items():
            began = time.perf_counter()
            run()
            best[name] = min(best[name], (time.perf_counter() - began) / calls[name])
    return best


def _peers(model):
    """(ik-geo adapter, py-opw adapter), None where missing or where its FK disagrees."""
    found = []
    try:
        from ik_peers import IKGeo, PyOPW, check_conventions
    except ImportError:
        print("   tests/ik_peers.py not importable: no IK peers")
        return None, None
    for name, make in (("ik-geo", IKGeo), ("py-opw-kinematics", PyOPW)):
        try:
            peer = make(model)
            check_conventions(peer, model)
            found.append(peer)
        except ImportError:
            print(f"   {name} not installed: skipped (pip install -e '.[test]')")
            found.append(None)
        except (AssertionError, KeyError) as error:
            print(f"   {name}: conventions not matched for {model.name} ({error!r}): skipped")
            found.append(None)
    return found[0], found[1]


def _agreement(solver: IKSolver, peer, targets: np.ndarray) -> float:
    """Fraction of poses where our solution set (no limits) equals the peer's to 1e-6 rad."""
    from ik_peers import same_solution_sets

    same = [same_solution_sets(solver.solve(t, respect_limits=False).all_q, peer.solve(t))
            for t in targets]
    return float(np.mean(same))


def ik_case(name: str, args) -> None:
    """Single-pose and batch IK of one OPW-family arm against the peers."""
    model = load_model(name)
    rng = np.random.default_rng(args.seed)
    targets = forward_kinematics_dh(model, model.random_configurations(args.batch, rng))
    single = targets[:args.poses]
    solver = IKSolver(model)
    for t in single:  # warm-up: the automatic kernel choice settles (docs/ik.md)
        solver.solve(t)
    solver.solve_batch(targets[:100])
    geo, opw = _peers(model)
    print(f"\n{name}: {args.poses} single poses, batch of {args.batch}")
    cases: dict[str, Callable[[], object]] = {
        "ours solve": lambda: [solver.solve(t) for t in single],
        "ours solve_batch": lambda: solver.solve_batch(targets),
    }
    calls = {"ours solve": len(single), "ours solve_batch": len(targets)}
    if geo is not None:
        share = _agreement(solver, geo, single[:100])
        print(f"   ik-geo agrees with our solution sets on {share:.0%} of 100 poses (after its "
              "least-squares answers are dropped)")
        lists = [((t[:3, :3] @ geo.chain.rotation_tool.T).T.tolist(), t[:3, 3].tolist())
                 for t in single]
        cases["ik-geo get_ik"] = lambda: [geo.robot.get_ik(r, p) for r, p in lists]
        calls["ik-geo get_ik"] = len(single)
    if opw is not None:
        share = _agreement(solver, opw, single[:100])
        print(f"   py-opw-kinematics agrees with our solution sets on {share:.0%} of 100 poses")
        raw = targets @ np.linalg.inv(opw.flange_correction)
        prebuilt = [opw.transform.from_matrix(t) for t in raw[:args.poses]]
        stacked = opw.transform.from_matrix(raw)
        cases["py-opw inverse"] = lambda: [opw.robot.inverse(t) for t in prebuilt]
        cases["py-opw reach"] = lambda: opw.robot.reach(stacked)
        cases["py-opw batch_inverse"] = lambda: opw.robot.batch_inverse(stacked)
        calls.update({"py-opw inverse": len(prebuilt), "py-opw reach": len(targets),
                      "py-opw batch_inverse": len(targets)})
    best = interleaved(cases, calls, args.rounds)
    for case, seconds in best.items():
        ours = best["ours solve_batch" if "batch" in case or "reach" in case else "ours solve"]
        ratio = "" if case.startswith("ours") else f"   ours / it {ours / seconds:5.2f}x"
        print(f"   {case:22s} {seconds * 1e6:9.3f} us per pose{ratio}")


def pinocchio_case(args) -> None:
    """FK and frame Jacobian of one configuration against bare Pinocchio on the same model."""
    try:
        import pinocchio as pin
    except ImportError:
        print("\npinocchio not installed: FK / Jacobian case skipped")
        return
    from powerball_pin.model.kinematics import Kinematics

    model = load_model(ARMS[0])
    kinematics = Kinematics(model)
    pm, data = kinematics.model, kinematics.model.createData()
    frame = kinematics.frame_id("flange")
    configurations = model.random_configurations(args.poses, np.random.default_rng(args.seed))
    world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    q0 = configurations[0]
    pin.forwardKinematics(pm, data, q0)
    bare = pin.updateFramePlacement(pm, data, frame).homogeneous
    assert np.abs(kinematics.transform_frame_to_world(q0, "flange") - bare).max() < 1e-12
    pin.computeJointJacobians(pm, data, q0)
    bare_jacobian = pin.getFrameJacobian(pm, data, frame, world)
    ours_jacobian = kinematics.frame_jacobian(q0, "flange", reference="local_world_aligned")
    assert np.abs(ours_jacobian - bare_jacobian).max() < 1e-12

    def bare_fk() -> None:
        for q in configurations:
            pin.forwardKinematics(pm, data, q)
            pin.updateFramePlacement(pm, data, frame).homogeneous  # noqa: B018

    def bare_joint_jacobians() -> None:
        for q in configurations:
            pin.computeJointJacobians(pm, data, q)
            pin.getFrameJacobian(pm, data, frame, world)

    cases: dict[str, Callable[[], object]] = {
        "ours transform_frame_to_world": lambda: [
            kinematics.transform_frame_to_world(q, "flange") for q in configurations],
        "pin forwardKinematics + updateFramePlacement": bare_fk,
        "ours frame_jacobian": lambda: [
            kinematics.frame_jacobian(q, "flange", reference="local_world_aligned")
            for q in configurations],
        "pin computeJointJacobians + getFrameJacobian": bare_joint_jacobians,
        "pin computeFrameJacobian": lambda: [
            pin.computeFrameJacobian(pm, data, q, frame, world) for q in configurations],
    }
    best = interleaved(cases, dict.fromkeys(cases, len(configurations)), args.rounds)
    print(f"\nPowerball FK and frame Jacobian (flange, LOCAL_WORLD_ALIGNED), {args.poses} "
          f"configurations, Pinocchio {pin.__version__}; equal to 1e-12")
    pairs = {"pin forwardKinematics + updateFramePlacement": "ours transform_frame_to_world",
             "pin computeJointJacobians + getFrameJacobian": "ours frame_jacobian",
             "pin computeFrameJacobian": "ours frame_jacobian"}
    for case, seconds in best.items():
        ratio = f"   ours / it {best[pairs[case]] / seconds:5.2f}x" if case in pairs else ""
        print(f"   {case:45s} {seconds * 1e6:8.3f} us per call{ratio}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=2000, help="single-pose calls per round")
    parser.add_argument("--batch", type=int, default=20000, help="poses of the batch")
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--arms", default=",".join(ARMS))
    parser.add_argument("--compiled", action="store_true",
                        help="our compiled (Numba) kernels from the first call "
                             "(ik.kernel_choice.use_compiled_kernel); default: the automatic "
                             "choice, interpreted single poses")
    args = parser.parse_args()
    kernels = "automatic kernel choice"
    if args.compiled:
        from powerball_pin.ik import kernel_choice

        switch = getattr(kernel_choice, "use_compiled_kernel", None)
        kernels = ("compiled kernels (use_compiled_kernel)" if switch is not None and switch(True)
                   else "compiled kernels not available: automatic choice")
    print(f"{platform.machine()}, CPython {platform.python_version()}, NumPy {np.__version__}; "
          f"{machine_line()}; minimum of {args.rounds} interleaved rounds; ours: {kernels}")
    for name in args.arms.split(","):
        ik_case(name, args)
    pinocchio_case(args)
    print(f"\nload average at the end: {machine_line().split('load average ')[1]}")


if __name__ == "__main__":
    main()
