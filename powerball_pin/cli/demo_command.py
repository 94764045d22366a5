"""``powerball demo``: the main job on the embedded default model.

Simulates a joint-by-joint calibration run of a hidden perturbed Powerball
(simulator module) that is, by default, a realistic compliant arm (harmonic-drive
joint stiffness, sagging under gravity) with a small Hayati beta (0.1 deg) on joint 2,
estimates the joint-to-tracker delay, calibrates
(calibration pipeline) and prints a short summary, scoring the result against
the simulation's truth. Writes DIR/dataset/ and DIR/calibration/, and the marker
DIR/.powerball-demo.json (:mod:`.demo_marker`) by which a second run recognises its own output
and replaces it (any other non-empty directory needs ``--force``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from .arguments import add_force_argument
from .physics_arguments import add_physics_arguments, physics_settings, physics_summary
from .progress import Progress

DEMO_COMPLIANCE = "realistic"
DEMO_BETA_DEG = "0.1"


def register(subparsers: argparse._SubParsersAction) -> None:
    demo = subparsers.add_parser("demo", help="run the main job on the embedded Powerball model")
    demo.add_argument(
        "-o",
        "--output",
        metavar="DIR",
        default="demo-output",
        help="output directory: new, empty, the unchanged output of an earlier demo (replaced), or "
        "--force (default: demo-output)",
    )
    add_force_argument(demo)
    demo.add_argument("--seed", type=int, default=0, help="random seed")
    demo.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    add_physics_arguments(demo, compliance=DEMO_COMPLIANCE, beta=DEMO_BETA_DEG)
    demo.set_defaults(func=run_demo)


def run_demo(args: argparse.Namespace) -> int:
    from ..atomic_output import OutputError, check_output_directory, output_directory
    from .demo_marker import MARKER_NAME, demo_output_mismatch, write_marker

    out = Path(args.output)
    replace = args.force
    if not replace and (out / MARKER_NAME).exists() and not out.is_symlink() and out.is_dir():
        mismatch = demo_output_mismatch(out)
        if mismatch is not None:
            raise OutputError(
                f"{out}: output directory is not empty and not an unchanged output of powerball "
                f"demo ({mismatch}); choose a new directory or pass --force to replace it whole"
            )
        replace = True
        print(f"replacing {out}/: the unchanged output of an earlier powerball demo")
    check_output_directory(out, replace)
    with output_directory(out, replace) as staging:
        code = _demo(args, out, staging)
        write_marker(staging)
        return code


def _demo(args: argparse.Namespace, out: Path, staging: Path) -> int:
    from ..calibration.from_logs import calibrate_logs
    from ..calibration.report import write_outputs
    from ..calibration.summary import terminal_summary_lines
    from ..measurement.simulator import SimulationSettings, simulate_dataset
    from ..measurement.synchronisation import estimate_delay

    progress = Progress("demo", args.quiet)
    progress.stage("1/4 simulating the calibration run")
    simulation = simulate_dataset(SimulationSettings(seed=args.seed, **physics_settings(args)))
    simulation.write(staging / "dataset")
    print(f"true robot: {physics_summary(simulation.settings)}")
    print(
        f"simulated {simulation.settings.sequence} run of a perturbed "
        f"{simulation.nominal_model.name}: "
        f"{len(simulation.joints.timestamps_ns)} joint samples, "
        f"{len(simulation.tracker.timestamps_ns)} tracker "
        f"frames, {simulation.settings.marker_count} markers -> {out / 'dataset'}/"
    )
    progress.stage("2/4 estimating the joint-to-tracker delay")
    delay = estimate_delay(
        simulation.joints, simulation.tracker, model=simulation.nominal_model
    ).delay_s
    print(f"delay estimated {delay:.4f} s (true {simulation.settings.delay_s:.4f} s)")
    progress.stage("3/4 calibrating")
    calibration = calibrate_logs(
        simulation.joints, simulation.tracker, simulation.nominal_model, delay
    )
    result = calibration.result
    progress.stage("4/4 writing the model, URDF, report.json and plots")
    write_outputs(result, staging / "calibration", delay_s=calibration.delay_s,
                  sample_summary=calibration.samples.summary)
    for line in terminal_summary_lines(result, "report.json"):  # what calibrate prints
        print(line)
    signed = result.state.dh_table - simulation.true_model.dh_table()
    error = np.abs(signed)
    error[1, 1] = abs(
        signed[1, 1] - signed[2, 1]
    )  # only d2 - d3 is identifiable (parallel axes 2 and 3)
    free = result.space.free[:24].reshape(6, 4)
    lengths = error[:, 1:3][free[:, 1:3]].max() * 1e3
    angles = np.degrees(error[:, [0, 3]][free[:, [0, 3]]].max())
    print(
        f"largest error of the estimated DH values against the truth: {lengths:.3f} mm, "
        f"{angles:.4f} deg"
    )
    print(f"calibrated model, URDF, report.json and plots in {out / 'calibration'}/")
    return 0
