"""Benchmark: full calibration of 10,000 samples, our pipeline vs the thesis's Gauss-Newton port.

Same simulated data for both (a perturbed Powerball, one marker, 0.1 mm tracker
noise, a joint-by-joint sequence like the thesis's). The thesis port gets the
data aligned to the base with our start's camera pose (the thesis aligned with
CPA too), all 24 DH values free, the nominal start, pinv steps with the
golden-ratio relaxation. Prints time, iterations, final RMS error and the ratio.

    /work/venv/bin/python scripts/bench_calibration.py [--samples 10000] [--markers 1]
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from powerball_pin.calibration.pipeline import CalibrationOptions, calibrate
from powerball_pin.calibration.solvers import thesis_gauss_newton
from powerball_pin.calibration.synthetic import (
    ANGLE_STD,
    DEFAULT_CAMERA_POSE,
    DEFAULT_MARKER_OFFSETS,
    LENGTH_STD,
    SyntheticTruth,
    joint_by_joint_configurations,
    synthetic_observations,
)
from powerball_pin.model.dh_kinematics import joint_frame_transforms
from powerball_pin.model.model_file import default_model
from powerball_pin.model.perturbation import perturbed_model


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=10_000)
    parser.add_argument("--markers", type=int, default=1)
    parser.add_argument("--noise", type=float, default=1e-4, help="tracker noise per axis (m)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    rng = np.random.default_rng(args.seed)
    nominal = default_model()
    truth = SyntheticTruth(perturbed_model(nominal, rng, LENGTH_STD, ANGLE_STD, distribution="gaussian"), DEFAULT_CAMERA_POSE, DEFAULT_MARKER_OFFSETS[:args.markers],
                           args.noise)
    sweep = max(20, (args.samples - 70) // 6)
    q = joint_by_joint_configurations(nominal, start=np.array([0.3, -0.4, 0.6, 0.2, 0.5, 0.1]),
                                      samples_per_sweep=sweep)[:args.samples]
    observations = synthetic_observations(truth, q, rng)
    print(f"machine: {platform.machine()} {platform.processor() or ''}, python {platform.python_version()}; "
          f"{observations.sample_count} samples x {args.markers} marker(s), noise {args.noise * 1e3:.2f} mm")
    floor = args.noise * np.sqrt(3)

    calibrate(observations.subset(np.arange(0, observations.sample_count, 20)), nominal, CalibrationOptions(holdout_fraction=0.0))  # warm-up
    began = time.perf_counter()
    result = calibrate(observations, nominal)
    ours = time.perf_counter() - began
    iterations = result.training_solver.iterations + result.solver.iterations
    print(f"pipeline (CPA start, identifiability, LM soft_l1, held-out split, covariance): {ours:.3f} s, "
          f"{iterations} iterations (training + final), RMS {result.errors_after.rms * 1e3:.4f} mm "
          f"(held-out {result.holdout_after.rms * 1e3:.4f} mm; noise floor {floor * 1e3:.4f} mm); "
          f"LM solves alone {result.training_solver.time_s + result.solver.time_s:.3f} s")

    camera = result.start_state.transform_world_to_camera
    world = (observations.positions[:, 0] - camera[:3, 3]) @ camera[:3, :3]  # aligned to the base
    flange_origin = joint_frame_transforms(nominal, q)[:, -1, :3, 3]
    began = time.perf_counter()
    thesis = thesis_gauss_newton(nominal, q, world, nominal.dh_table())
    theirs = time.perf_counter() - began
    d = thesis.dh_table[:, 1]
    print(f"thesis Gauss-Newton port (24 DH, pinv, relaxation 0.618, mod 2 pi): {theirs:.3f} s, "
          f"{thesis.iterations} iterations, converged {thesis.converged}, RMS {thesis.history_rms[-1] * 1e3:.4f} mm; "
          f"d2 = {d[1]:.3f} m, d3 = {d[2]:.3f} m (nominal 0)")
    print(f"start RMS of the aligned data against nominal FK: "
          f"{np.sqrt(np.mean(np.sum((world - flange_origin) ** 2, axis=1))) * 1e3:.2f} mm (marker offset not modelled)")
    print(f"ratio thesis port / pipeline time: {theirs / ours:.2f}x; "
          f"final RMS ratio: {thesis.history_rms[-1] / result.errors_after.rms:.2f}x")


if __name__ == "__main__":
    main()
