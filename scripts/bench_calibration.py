"""Benchmark the calibration: thesis Gauss-Newton, compliance and beta, threads, growth with N.

All cases on simulated data in this process (a perturbed Powerball, 0.1 mm
tracker noise, a joint-by-joint sequence like the thesis's), each figure the
minimum of ``--repeat`` runs and printed as a ratio to its baseline:

1. pipeline vs a faithful port of the thesis Gauss-Newton (24 DH values, pinv
   steps, golden-ratio relaxation) on ``--samples`` samples;
2. compliant case: the true arm sags under gravity (compliance on joints 2, 3)
   and axis 3 is tilted (beta_2); calibration with compliance and beta free
   (``compliance="all", beta="on"``) against the geometric-only calibration
   (``compliance="none", beta="none"``) of the same data (target <= 1.3x);
   the default ``auto`` selection (k-fold cross-validation) is timed too;
3. one BLAS thread (the default) against the libraries' default thread count
   while two busy processes share the cores (``--no-load`` skips the load);
4. growth: time and peak traced memory (tracemalloc: NumPy's allocations) of
   the geometric calibration for N in ``--growth`` (default 1k..1M);
5. command (issue 26): ``powerball calibrate`` of a simulated 10,000-sample dataset
   (joint-by-joint, 160 Hz tracker) in a fresh interpreter, as a user runs it, with plots and
   with ``--no-plots``, with the delay estimated and with ``--delay`` given; wall and CPU time
   (the command and its plot workers), against ``python -c "import numpy"`` in the same run,
   interleaved, the minimum of ``--repeat`` runs (targets: 3 s with plots, 1.5 s without).

Wall times depend on what else runs on the machine; the CPU time of this
process (``time.process_time``, one BLAS thread) is what a run costs on a core
of its own, and cases 2 and 4 print both.

    python scripts/bench_calibration.py [--samples 10000] [--repeat 3] [--growth
    1000,10000,100000,1000000]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np
from timing import best_of, machine_line

from powerball_pin.calibration.observations import MarkerObservations
from powerball_pin.calibration.pipeline import CalibrationOptions, calibrate
from powerball_pin.calibration.solvers import thesis_gauss_newton
from powerball_pin.calibration.synthetic import (
    ANGLE_STD,
    DEFAULT_CAMERA_POSE,
    DEFAULT_MARKER_OFFSETS,
    LENGTH_STD,
    SyntheticTruth,
    joint_by_joint_configurations,
    marker_positions,
)
from powerball_pin.model.dh_kinematics import joint_frame_transforms
from powerball_pin.model.gravity import deflected_configuration
from powerball_pin.model.model_file import default_model
from powerball_pin.model.perturbation import perturbed_model

START = np.array([0.3, -0.4, 0.6, 0.2, 0.5, 0.1])
COMPLIANCE = [0.0, 1.0e-4, 1.5e-4, 0.0, 0.0, 0.0]  # rad/Nm (stiffness 10,000 and 6,700 Nm/rad)
BETA = [0.0, 1.5e-3, 0.0, 0.0, 0.0, 0.0]  # rad


def observations_of(count: int, markers: int, noise: float, seed: int, compliant: bool = False):
    """Simulated samples of a perturbed (optionally compliant, beta-tilted) Powerball, and the
    truth."""
    rng = np.random.default_rng(seed)
    nominal = default_model()
    true = perturbed_model(nominal, rng, LENGTH_STD, ANGLE_STD, distribution="gaussian")
    if compliant:
        true = true.with_compliances(COMPLIANCE).with_betas(BETA)
    truth = SyntheticTruth(true, DEFAULT_CAMERA_POSE, DEFAULT_MARKER_OFFSETS[:markers], noise)
    sweep = max(20, (count - 70) // 6)
    q = joint_by_joint_configurations(nominal, start=START, samples_per_sweep=sweep)
    q = np.resize(q, (count, 6)) if len(q) < count else q[:count]
    positions = marker_positions(truth, deflected_configuration(true, q), rng)
    stamps = (np.arange(count) * 0.01e9).astype(np.int64)
    names = tuple(f"marker_{k + 1}" for k in range(markers))
    return nominal, truth, MarkerObservations(q, positions, names, stamps)


def best_of_cpu(function, repeats: int) -> float:
    """Smallest CPU time of this process over ``repeats`` runs (s): what the run costs on a core of
    its own."""
    times = []
    for _ in range(repeats):
        start = time.process_time()
        function()
        times.append(time.process_time() - start)
    return min(times)


def _busy(stop) -> None:
    while not stop.is_set():
        sum(i * i for i in range(10_000))


def against_thesis(args) -> None:
    nominal, _, observations = observations_of(args.samples, args.markers, args.noise, args.seed)
    floor = args.noise * np.sqrt(3)
    calibrate(observations.subset(np.arange(0, observations.sample_count, 20)), nominal,
              CalibrationOptions(holdout_fraction=0.0))  # warm-up
    results = []
    ours = best_of(lambda: results.append(calibrate(observations, nominal)), args.repeat)
    result = results[-1]
    iterations = result.training_solver.iterations + result.solver.iterations
    print(
        "1. pipeline (start, identifiability, beta/compliance selection, LM soft_l1, held-out, "
        "covariance): "
        f"{ours:.3f} s, {iterations} iterations (training + final), RMS "
        f"{result.errors_after.rms * 1e3:.4f} mm "
        f"(held-out {result.holdout_after.rms * 1e3:.4f} mm; noise floor {floor * 1e3:.4f} mm)"
    )
    q = observations.q
    camera = result.start_state.transform_world_to_camera
    world = (observations.positions[:, 0] - camera[:3, 3]) @ camera[:3, :3]  # aligned to the base
    flange_origin = joint_frame_transforms(nominal, q)[:, -1, :3, 3]
    began = time.perf_counter()
    thesis = thesis_gauss_newton(nominal, q, world, nominal.dh_table())
    theirs = time.perf_counter() - began
    d = thesis.dh_table[:, 1]
    print(
        f"   thesis Gauss-Newton port: {theirs:.3f} s, {thesis.iterations} iterations, converged "
        f"{thesis.converged}, RMS {thesis.history_rms[-1] * 1e3:.4f} mm; d2 = {d[1]:.3f} m, d3 = "
        f"{d[2]:.3f} m; "
        "start RMS against nominal FK "
        f"{np.sqrt(np.mean(np.sum((world - flange_origin) ** 2, 1))) * 1e3:.2f} mm"
    )
    print(
        f"   ratio thesis port / pipeline time: {theirs / ours:.2f}x; "
        f"final RMS ratio: {thesis.history_rms[-1] / result.errors_after.rms:.2f}x"
    )


def compliant_case(args) -> None:
    nominal, _, observations = observations_of(
        10_000, args.markers, args.noise, args.seed, compliant=True
    )
    floor = args.noise * np.sqrt(3)
    runs = {"geometric only": CalibrationOptions(compliance="none", beta="none"),
            "compliance and beta free": CalibrationOptions(compliance="all", beta="on"),
            "auto (5-fold selection)": CalibrationOptions()}
    times, results, cpu = {}, {}, {}
    for label, options in runs.items():
        times[label] = best_of(
            lambda options=options, label=label: results.__setitem__(
                label, calibrate(observations, nominal, options)
            ),
            args.repeat,
        )
        cpu[label] = best_of_cpu(
            lambda options=options: calibrate(observations, nominal, options), args.repeat
        )
    base, base_cpu = times["geometric only"], cpu["geometric only"]
    print(
        "2. compliant arm (10,000 samples, compliance 1e-4/1.5e-4 rad/Nm on joints 2/3, beta_2 1.5 "
        "mrad):"
    )
    for label, seconds in times.items():
        result = results[label]
        chosen = (
            ", ".join(result.model_selection.chosen)
            if result.model_selection.mode == "auto"
            else "explicit"
        )
        print(
            f"   {label}: {seconds:.3f} s wall ({seconds / base:.2f}x geometric), {cpu[label]:.3f} "
            "s CPU "
            f"({cpu[label] / base_cpu:.2f}x), held-out RMS "
            f"{result.holdout_after.rms * 1e3:.4f} mm (floor {floor * 1e3:.4f}), terms: {chosen}; "
            f"compliance_2 {result.compliance[1]:.4g}, compliance_3 {result.compliance[2]:.4g} "
            "rad/Nm, "
            f"beta_2 {result.beta[1]:.4g} rad"
        )


def threads_under_load(args) -> None:
    nominal, _, observations = observations_of(args.samples, args.markers, args.noise, args.seed)
    stop = multiprocessing.Event()
    workers = (
        []
        if args.no_load
        else [multiprocessing.Process(target=_busy, args=(stop,)) for _ in range(2)]
    )
    for worker in workers:
        worker.start()
    try:
        one = best_of(
            lambda: calibrate(observations, nominal, CalibrationOptions(threads=1)), args.repeat
        )
        default = best_of(
            lambda: calibrate(observations, nominal, CalibrationOptions(threads=None)), args.repeat
        )
    finally:
        stop.set()
        for worker in workers:
            worker.join()
    load = "no load" if args.no_load else "two busy processes beside it"
    print(
        f"3. {args.samples} samples, {load}: one BLAS thread {one:.3f} s, library default threads "
        f"{default:.3f} s: default / one = {default / one:.2f}x"
    )


def growth(args) -> None:
    terms = "geometric calibration" if args.growth_terms == "none" else (
        "compliance and beta auto: with the model selection (cross-validated on at most 50,000 "
        "thinned training samples)")
    print(f"4. growth ({terms}; time and peak traced memory above the data):")
    previous = None
    for count in (int(n) for n in args.growth.split(",")):
        nominal, _, observations = observations_of(count, args.markers, args.noise, args.seed)
        options = CalibrationOptions(compliance=args.growth_terms, beta=args.growth_terms)
        repeat = args.repeat if count <= 100_000 else 1
        seconds = best_of(
            lambda nominal=nominal, observations=observations, options=options: calibrate(
                observations, nominal, options
            ),
            repeat,
        )
        cpu = best_of_cpu(
            lambda nominal=nominal, observations=observations, options=options: calibrate(
                observations, nominal, options
            ),
            repeat,
        )
        tracemalloc.start()
        calibrate(observations, nominal, options)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        scale = (
            ""
            if previous is None
            else f", x{cpu / previous[1]:.1f} CPU time for x{count / previous[0]:.0f} N"
        )
        print(
            f"   N = {count:>9,}: {seconds:7.3f} s wall, {cpu:7.3f} s CPU "
            f"({cpu / count * 1e6:6.2f} us/sample), "
            f"peak +{peak / 2**20:7.1f} MB{scale}"
        )
        previous = (count, cpu)


def _run_child(command: list[str]) -> tuple[float, float]:
    """(wall, CPU) seconds of one subprocess run, CPU of it and its children (plot workers)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    began = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - began
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def command_wall(args) -> None:
    """``powerball calibrate`` of about 10,000 samples in a fresh interpreter: plots or not,
    delay estimated or given."""
    from powerball_pin.measurement.simulator import SimulationSettings, simulate_dataset

    print(f"\n5. powerball calibrate, fresh interpreter ({machine_line()})")
    with tempfile.TemporaryDirectory() as directory:
        data, out = Path(directory) / "run", Path(directory) / "out"
        settings = SimulationSettings(seed=args.seed, tracker_rate_hz=160.0)
        simulation = simulate_dataset(settings)
        simulation.write(data)
        base = [sys.executable, "-m", "powerball_pin", "calibrate", str(data), "-o", str(out),
                "--force", "--quiet"]
        cases = {
            'python -c "import numpy" (baseline)': [sys.executable, "-c", "import numpy"],
            "calibrate, plots, delay estimated": base,
            "calibrate --no-plots, delay estimated": [*base, "--no-plots"],
            "calibrate, plots, --delay given": [*base, "--delay", f"{settings.delay_s}"],
            "calibrate --no-plots, --delay given": [*base, "--delay", f"{settings.delay_s}",
                                                    "--no-plots"],
        }
        best = {name: (float("inf"), float("inf")) for name in cases}
        for _ in range(args.repeat):  # interleaved: each round runs every case once
            for name, command in cases.items():
                wall, cpu = _run_child(command)
                best[name] = (min(best[name][0], wall), min(best[name][1], cpu))
        samples = json.loads((out / "report.json").read_text())["samples"]["used"]
        print(f"   {samples} samples; minimum of {args.repeat} interleaved runs; "
              f"load average now {os.getloadavg()[0]:.1f}")
        numpy_wall = best['python -c "import numpy" (baseline)'][0]
        for name, (wall, cpu) in best.items():
            print(f"   {name:40s} wall {wall:6.2f} s ({wall / numpy_wall:5.1f}x numpy)   "
                  f"CPU {cpu:6.2f} s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=10_000)
    parser.add_argument("--markers", type=int, default=1)
    parser.add_argument("--noise", type=float, default=1e-4, help="tracker noise per axis (m)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--growth", default="1000,10000,100000,1000000")
    parser.add_argument(
        "--growth-terms", choices=("none", "auto"), default="none",
        help="growth case: geometric only (none) or with the model selection (auto)",
    )
    parser.add_argument(
        "--no-load", action="store_true", help="threads case without the two busy processes"
    )
    parser.add_argument(
        "--only", choices=("thesis", "compliant", "threads", "growth", "command"), default=None
    )
    args = parser.parse_args()
    print(
        f"machine: {platform.machine()} {platform.processor() or ''}, {os.cpu_count()} cores, "
        "python "
        f"{platform.python_version()}, load average {os.getloadavg()[0]:.2f}; {args.markers} "
        "marker(s), "
        f"noise {args.noise * 1e3:.2f} mm; minimum of {args.repeat} runs"
    )
    cases = {
        "thesis": against_thesis,
        "compliant": compliant_case,
        "threads": threads_under_load,
        "growth": growth,
        "command": command_wall,
    }
    for name, case in cases.items():
        if args.only in (None, name):
            case(args)


if __name__ == "__main__":
    main()
