"""Benchmark: batched NumPy DH forward kinematics against a per-configuration Pinocchio loop,
and the single-call wrapper against bare Pinocchio.

Batch: both run in this process on the same 100,000 configurations of the nominal Powerball;
prints configurations per second for each and the ratio, and checks they agree.
Single call (issue 14): ``Kinematics.transform_frame_to_world`` against bare
``forwardKinematics`` + ``updateFramePlacement`` + ``.homogeneous``, and ``frame_jacobian``
against bare ``computeFrameJacobian``, one configuration per call; minimum over many runs.

    python scripts/bench_fk.py [--count N]
"""

from __future__ import annotations

import argparse
import platform
import timeit

import numpy as np
import pinocchio as pin
from timing import best_of

from powerball_pin import Kinematics, default_model, forward_kinematics_dh


def interleaved(bare, wrapped, calls: int = 2_000, repeats: int = 300) -> tuple[float, float]:
    """Fastest mean time of one call (seconds) of each, measured alternately so both see the same
    load."""
    best_bare = best_wrapped = float("inf")
    for _ in range(repeats):
        best_bare = min(best_bare, timeit.timeit(bare, number=calls) / calls)
        best_wrapped = min(best_wrapped, timeit.timeit(wrapped, number=calls) / calls)
    return best_bare, best_wrapped


def single_call_ratios(kinematics: Kinematics) -> None:
    model, data, frame_id = kinematics.model, kinematics.data, kinematics.flange_frame_id
    q = kinematics.robot_model.random_configurations(1, np.random.default_rng(1))[0]
    compliance = np.full(6, 1e-4)
    loaded = Kinematics(kinematics.robot_model.with_compliances(compliance))
    world_aligned = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

    def bare_fk():
        pin.forwardKinematics(model, data, q)
        return pin.updateFramePlacement(model, data, frame_id).homogeneous

    def bare_loaded_fk():
        q_eff = q - compliance * pin.computeGeneralizedGravity(model, data, q)
        pin.forwardKinematics(model, data, q_eff)
        return pin.updateFramePlacement(model, data, frame_id).homogeneous

    rows = [
        ("FK          ", bare_fk, lambda: kinematics.transform_frame_to_world(q)),
        (
            "Jacobian    ",
            lambda: pin.computeFrameJacobian(model, data, q, frame_id, world_aligned),
            lambda: kinematics.frame_jacobian(q),
        ),
        (
            "FK deflected",
            bare_loaded_fk,
            lambda: loaded.transform_frame_to_world(q, deflected=True),
        ),
    ]
    for name, bare, wrapped in rows:
        bare_time, wrapped_time = interleaved(bare, wrapped)
        print(
            f"single {name}: Kinematics {wrapped_time * 1e6:5.2f} us, bare Pinocchio "
            f"{bare_time * 1e6:5.2f} us, "
            f"ratio {wrapped_time / bare_time:.2f}x   (target <= 2.5x)"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=100_000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    model = default_model()
    kinematics = Kinematics(model)
    q = model.random_configurations(args.count, np.random.default_rng(0))

    batch_time = best_of(lambda: forward_kinematics_dh(model, q), args.repeats)
    loop_time = best_of(lambda: kinematics.transforms_frame_to_world(q), max(1, args.repeats - 2))
    error = np.abs(forward_kinematics_dh(model, q) - kinematics.transforms_frame_to_world(q)).max()

    print(
        f"machine: {platform.machine()} {platform.processor() or ''} "
        f"({platform.python_implementation()} "
        f"{platform.python_version()}), {args.count} configurations"
    )
    print(
        f"NumPy DH batch      : {args.count / batch_time:12,.0f} configurations/s "
        f"({batch_time * 1e3:.1f} ms)"
    )
    print(
        f"Pinocchio loop      : {args.count / loop_time:12,.0f} configurations/s "
        f"({loop_time * 1e3:.1f} ms)"
    )
    print(
        f"ratio batch / loop  : {loop_time / batch_time:.1f}x   (target >= 10x); max |dT| = "
        f"{error:.1e}"
    )
    single_call_ratios(kinematics)


if __name__ == "__main__":
    main()
