"""Re-check the SRDF's never-colliding pairs on many configurations the export never saw.

``powerball export ros-package --moveit`` marks a link pair "Never" when it stays apart in 10,000
random configurations (seed 0, uniform in the joint limits). This script computes those pairs the
same way, then counts collisions of every link pair on ``--check`` other configurations (default
100,000, seed 1) and prints, per pair, the export's reason and the new count. A "Never" pair with a
nonzero count is a pair the export should not have disabled (exit status 1).

    python scripts/check_collision_pairs.py [--model FILE] [--samples 10000] [--check 100000]
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from powerball_pin import default_model, load_model
from powerball_pin.model.collision_pairs import (
    DEFAULT_SAMPLES,
    disabled_collision_pairs,
    link_collision_counts,
)


def main() -> int:
    """Run the check and print the table.

    Returns:
        0 when no never-colliding pair collides on the check configurations, else 1.
    """
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", help="model file (default: the bundled Powerball)")
    parser.add_argument("--samples", type=int, default=DEFAULT_SAMPLES)
    parser.add_argument("--check", type=int, default=100_000)
    args = parser.parse_args()
    model = default_model() if args.model is None else load_model(args.model)
    start = time.perf_counter()
    disabled = {(p.link1, p.link2): p.reason for p in disabled_collision_pairs(model, args.samples)}
    export_time = time.perf_counter() - start
    q = model.random_configurations(args.check, np.random.default_rng(1))
    start = time.perf_counter()
    counts = link_collision_counts(model, q)
    check_time = time.perf_counter() - start
    print(f"{model.name}: pairs from {args.samples} samples in {export_time:.1f} s; "
          f"checked on {args.check} new configurations in {check_time:.1f} s")
    bad = 0
    for pair, count in counts.items():
        reason = disabled.get(pair, "checked")
        flag = ""
        if reason == "Never" and count:
            flag, bad = "  <-- collides", bad + 1
        print(f"  {pair[0]:>10} {pair[1]:<10} {reason:<8} {count:>7} / {args.check}{flag}")
    for pair, reason in disabled.items():
        if reason == "Adjacent":
            print(f"  {pair[0]:>10} {pair[1]:<10} Adjacent (not checked)")
    print("never-colliding pairs that collided:", bad)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
