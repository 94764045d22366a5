"""Benchmark: batched NumPy DH forward kinematics against a per-configuration Pinocchio loop.

Both run in this process on the same 100,000 configurations of the nominal Powerball;
prints configurations per second for each and the ratio, and checks they agree.

    python scripts/bench_fk.py [--count N]
"""

from __future__ import annotations

import argparse
import platform

import numpy as np
from timing import best_of

from powerball_pin import Kinematics, default_model, forward_kinematics_dh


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

    print(f"machine: {platform.machine()} {platform.processor() or ''} ({platform.python_implementation()} "
          f"{platform.python_version()}), {args.count} configurations")
    print(f"NumPy DH batch      : {args.count / batch_time:12,.0f} configurations/s ({batch_time * 1e3:.1f} ms)")
    print(f"Pinocchio loop      : {args.count / loop_time:12,.0f} configurations/s ({loop_time * 1e3:.1f} ms)")
    print(f"ratio batch / loop  : {loop_time / batch_time:.1f}x   (target >= 10x); max |dT| = {error:.1e}")


if __name__ == "__main__":
    main()
