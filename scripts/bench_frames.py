"""Benchmark: ``Kinematics`` build and one FK with many flat fixed frames (issue 25, item 4).

Builds the nominal Powerball with N fixed frames, each under the flange, and times
``Kinematics(model)`` plus one ``transform_frame_to_world`` of the last frame, the minimum of
``--repeats`` runs, against the same with no frames (the baseline, interleaved in the same run).
The ratio per frame shows whether the build is linear in N (it was quadratic: 64,000 frames took
81 s, 79 s of it in Pinocchio's model build, whose ``addFrame`` searches every existing frame).
The model-file parse is timed separately (``model_from_yaml`` of the same model).

    PYTHONPATH=$PWD python scripts/bench_frames.py [--frames 4000 16000 64000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from timing import best_of

from powerball_pin.model.kinematics import Kinematics
from powerball_pin.model.model_file import default_model, model_from_yaml, model_to_yaml
from powerball_pin.model.robot_model import FixedFrame


def flat_model(count: int):
    offset = np.eye(4)
    offset[:3, 3] = [0.0, 0.0, 0.01]
    frames = tuple(FixedFrame(f"f{i}", "dh_flange", offset) for i in range(count))
    return default_model().with_frames(frames)


def build_and_fk(model, last: str) -> None:
    Kinematics(model).transform_frame_to_world(np.zeros(6), last)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, nargs="+", default=[4000, 16000, 64000])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(f"python {platform.python_version()}, {platform.machine()}, load average "
          f"{' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    baseline_model = default_model()
    for count in args.frames:
        model = flat_model(count)
        baseline = best_of(lambda: build_and_fk(baseline_model, "dh_flange"), args.repeats)
        with_frames = best_of(lambda m=model, c=count: build_and_fk(m, f"f{c - 1}"),
                              args.repeats)
        text = model_to_yaml(model)
        parse = best_of(lambda t=text: model_from_yaml(t, "flat.yaml"), 1)
        print(f"{count:>6} frames: Kinematics + FK {with_frames:.3f} s (no frames {baseline:.3f} s,"
              f" {with_frames / baseline:.1f}x; {1e6 * (with_frames - baseline) / count:.2f} us "
              f"per frame); model-file parse {parse:.2f} s ({len(text) / 1e6:.1f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
