"""How often does the calibration's ``auto`` selection keep compliance, and how often does it add a
term that is not there? Simulated static campaigns (the project's simulator, as in
tests/test_calibration_selection.py), each figure a count over ``--seeds`` seeds.

    python scripts/selection_rates.py [--seeds 20] [--poses 20,30,40] [--readings 1,10]
        [--scales 1,0] [--noise-mm 0.02,0.03,0.04,0.05]

``--scales`` multiplies the simulator's realistic Powerball compliance (0: a rigid arm, every
added term a false positive; small factors measure the power of the test). Noise levels are used
in turn over the seeds. Prints per campaign: compliance kept, terms added, the median and largest
held-out RMS over the noise floor (sigma sqrt 3), the largest p of compliance, the wall and CPU
time per calibration, the machine and its load.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from test_calibration_selection import FAST, campaign

from powerball_pin.calibration.pipeline import calibrate


def _floats(text: str) -> list[float]:
    return [float(x) for x in text.split(",")]


def main() -> None:
    """Parse the arguments, run the campaigns, print one line each."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--poses", default="20,30,40")
    parser.add_argument("--readings", default="1,10")
    parser.add_argument("--scales", default="1,0")
    parser.add_argument("--noise-mm", default="0.02,0.03,0.04,0.05")
    args = parser.parse_args()
    noise = [x * 1e-3 for x in _floats(args.noise_mm)]
    print(f"{platform.machine()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}")
    for poses in (int(x) for x in args.poses.split(",")):
        for readings in (int(x) for x in args.readings.split(",")):
            for scale in _floats(args.scales):
                kept = added = 0
                ratios, p_values = [], []
                wall, cpu = time.perf_counter(), time.process_time()
                for seed in range(args.seeds):
                    sigma = noise[seed % len(noise)]
                    nominal, _, observations = campaign(100 + seed, poses, sigma, scale, readings)
                    result = calibrate(observations, nominal, FAST)
                    chosen = result.model_selection.chosen
                    kept += "compliance" in chosen
                    added += len(chosen)
                    ratios.append(result.holdout_after.rms / (sigma * np.sqrt(3)))
                    p_values += [c.p_value for c in result.model_selection.candidates
                                 if c.name == "geometric + compliance"]
                wall = (time.perf_counter() - wall) / args.seeds
                cpu = (time.process_time() - cpu) / args.seeds
                print(f"{poses} poses x 3 points, {readings} reading(s), compliance x {scale:g}: "
                      f"kept {kept}/{args.seeds}, terms added {added}, held-out/floor median "
                      f"{np.median(ratios):.2f} max {max(ratios):.2f}, largest p of compliance "
                      f"{max(p_values):.2g}; {wall:.2f} s wall, {cpu:.2f} s CPU per calibration "
                      f"(load {os.getloadavg()[0]:.1f})", flush=True)


if __name__ == "__main__":
    main()
