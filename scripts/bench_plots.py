"""Benchmark the calibration plots: ``write_plots`` of a 10,000-sample calibration, each plot.

Issue 26 asks ``powerball calibrate`` of 10,000 samples to draw its plots in 3 s of wall time.
A simulated joint-by-joint calibration (a perturbed Powerball, 0.1 mm tracker noise, three
markers, ``--samples`` samples) is made once; then every plot is drawn and saved ``--repeat``
times and the fastest run is printed, with its ratio to the baseline of the same run: an empty
figure of the same size saved as PNG (what a plot costs before it draws anything). Last, all of
them as ``powerball calibrate`` draws them, ``plot_jobs.start_plots`` (two workers forked from
this process, where Matplotlib is already imported: the command's workers import it themselves),
against ``write_plots`` in this process, interleaved.

    python scripts/bench_plots.py [--samples 10000] [--repeat 5]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from timing import best_of, machine_line

from powerball_pin.calibration import plots
from powerball_pin.calibration.pipeline import calibrate
from powerball_pin.calibration.plot_jobs import start_plots
from powerball_pin.calibration.synthetic import (
    ANGLE_STD,
    DEFAULT_CAMERA_POSE,
    DEFAULT_MARKER_OFFSETS,
    LENGTH_STD,
    SyntheticTruth,
    joint_by_joint_configurations,
    synthetic_observations,
)
from powerball_pin.model.model_file import default_model
from powerball_pin.model.perturbation import perturbed_model


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=10_000)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    nominal = default_model()
    truth = SyntheticTruth(perturbed_model(nominal, rng, LENGTH_STD, ANGLE_STD,
                                           distribution="gaussian"),
                           DEFAULT_CAMERA_POSE, DEFAULT_MARKER_OFFSETS, 1e-4)
    q = joint_by_joint_configurations(nominal, start=np.array([0, 0.5, 1.0, 0, 0.8, 0]),
                                      samples_per_sweep=args.samples // 6)
    began = time.perf_counter()
    result = calibrate(synthetic_observations(truth, q, rng), nominal)
    print(f"calibration of {q.shape[0]} samples ({result.observations.measurement_count} marker "
          f"positions): {time.perf_counter() - began:.2f} s (once)")
    print(machine_line())
    with tempfile.TemporaryDirectory() as directory:
        out = Path(directory)
        baseline = best_of(lambda: plots._save(Figure(figsize=(10, 7.5)), out / "empty.png"),
                           args.repeat)
        series = best_of(lambda: plots.error_series(result), args.repeat)
        print(f"{'empty 10 x 7.5 in figure saved (baseline)':44s} {baseline:7.3f} s   1.0x")
        print(f"{'error_series (the predictions plotted)':44s} {series:7.3f} s "
              f"{series / baseline:5.1f}x")
        e = plots.error_series(result)
        before, after = e["measured"] - e["before"], e["measured"] - e["after"]
        figures = {
            "per_axis": lambda: plots.plot_errors_over_time(result, before, after, e["times"],
                                                            e["sample_times"]),
            "error_histogram": lambda: plots.plot_error_histogram(result, before, after),
            "parameter_convergence": lambda: plots.plot_parameter_convergence(result),
            "track_errors": lambda: plots.plot_track_errors(result, before, after,
                                                            e["sample_index"]),
            "error_per_iteration": lambda: plots.plot_error_per_iteration(result),
            "cpa_axes": lambda: plots.plot_cpa_axes(result),
        }
        total = series
        for name, make in figures.items():
            seconds = best_of(lambda make=make, name=name: plots._save(make(), out / f"{name}.png"),
                              args.repeat)
            total += seconds
            print(f"{name + '.png':44s} {seconds:7.3f} s {seconds / baseline:5.1f}x")
        print(f"{'sum of the above':44s} {total:7.3f} s")
        serial, workers = float("inf"), float("inf")
        for _ in range(args.repeat):  # interleaved
            serial = min(serial, best_of(lambda: plots.write_plots(result, out), 1))
            workers = min(workers, best_of(lambda: start_plots(result, out, 2).wait(), 1))
        print(f"{'write_plots (all, in this process)':44s} {serial:7.3f} s "
              f"{serial / baseline:5.1f}x")
        print(f"{'start_plots(workers=2).wait() (as calibrate)':44s} {workers:7.3f} s "
              f"{workers / baseline:5.1f}x   ({workers / serial:.2f}x in this process)")
        print(f"{machine_line()} at the end")


if __name__ == "__main__":
    main()
