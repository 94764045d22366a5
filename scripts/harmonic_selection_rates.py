"""How often does ``harmonics="auto"`` keep a joint-angle harmonic error that is there, and add one
that is not? Static campaigns like the real laser-tracker ones, each figure a count over seeds.

    python scripts/harmonic_selection_rates.py [--seeds 20] [--poses 20,30,40] [--readings 1,10]

The true arm is the nominal Powerball with Gaussian DH errors (tests/test_calibration_harmonics.py's
draw) and, when present, a 1 mrad once-per-revolution error on joint 4 ((s, c) = (0.8, -0.6)
mrad); 3 markers, 0.03 mm tracker noise; with ``readings`` > 1 every pose is read that many times
(the encoders jitter by 1e-6 rad, the tracker measures again). Calibrated with beta and compliance
off and ``harmonics="auto"`` (every joint a candidate). Prints per campaign: present kept, terms
added when absent, the wall and CPU time, the machine and its load. This is the script behind the
harmonic rates in docs/calibration.md on other seeds (2000 + s) than the test's
(tests/test_calibration_harmonics.py, 1000 + s, every campaign size), so the two check each other.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from test_calibration_harmonics import harmonic_selection_counts


def main() -> None:
    """Parse the arguments, run the campaigns, print one line each."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--poses", default="20,30,40")
    parser.add_argument("--readings", default="1,10")
    args = parser.parse_args()
    print(f"{platform.processor() or platform.machine()}, load {os.getloadavg()[0]:.1f}")
    for poses in (int(p) for p in args.poses.split(",")):
        for readings in (int(r) for r in args.readings.split(",")):
            wall, cpu = time.perf_counter(), time.process_time()
            kept, added = harmonic_selection_counts(poses, readings,
                                                    range(2000, 2000 + args.seeds))
            runs = 2 * args.seeds
            print(f"{poses} poses x {readings} readings: harmonic kept {kept}/{args.seeds}, "
                  f"terms added {added} (of {args.seeds} absent, {args.seeds} present), "
                  f"{(time.perf_counter() - wall) / runs:.2f} s wall, "
                  f"{(time.process_time() - cpu) / runs:.2f} s CPU per calibration")


if __name__ == "__main__":
    main()
