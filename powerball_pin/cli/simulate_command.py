"""``powerball simulate``: write a simulated calibration dataset (joints.csv, tracker.csv, metadata,
truth)."""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

from ..measurement.simulation_settings import SEQUENCE_KINDS, SimulationSettings
from . import CliError
from .arguments import add_force_argument, add_model_argument, finite_float, model_from_args
from .physics_arguments import add_physics_arguments, physics_settings, physics_summary


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "simulate",
        help="simulate a calibration run of a hidden true robot and write it as a dataset "
             "directory",
        description="Writes DIR/joints.csv, DIR/tracker.csv, DIR/dataset.json, "
                    "DIR/model_nominal.yaml and the "
        "ground truth DIR/truth.json (which calibration must not read). Units: metres, radians, "
        "seconds.",
    )
    parser.add_argument("-o", "--output", required=True, metavar="DIR",
                        help="dataset directory to write: must be new or empty (or --force)")
    add_force_argument(parser)
    add_model_argument(parser)
    defaults = SimulationSettings()
    parser.add_argument(
        "--seed", type=int, default=defaults.seed, help="random seed (default: %(default)s)"
    )
    parser.add_argument(
        "--sequence",
        choices=SEQUENCE_KINDS,
        default=defaults.sequence,
        help="motion: joint-by-joint (the thesis's), multi-joint, or static-poses (laser-tracker "
        "style, one sample per pose) (default: %(default)s)",
    )
    parser.add_argument(
        "--markers",
        type=int,
        default=defaults.marker_count,
        help="markers on the tool (default: 3)",
    )
    parser.add_argument(
        "--poses",
        type=int,
        default=None,
        help="poses of a multi-joint / static-poses run (default: 12 / 40)",
    )
    _add_recording_arguments(parser, defaults)
    _add_true_robot_arguments(parser, defaults)
    add_physics_arguments(parser)
    parser.set_defaults(func=run_simulate)


def _add_recording_arguments(parser: argparse.ArgumentParser,
                             defaults: SimulationSettings) -> None:
    """The tracker's noise, bias, dropouts and outliers; the streams' delay, gaps and rates."""
    parser.add_argument(
        "--noise-mm",
        type=finite_float,
        default=defaults.noise_m * 1e3,
        help="tracker noise sigma per axis in mm (default: %(default)s)",
    )
    parser.add_argument(
        "--bias-mm",
        type=finite_float,
        nargs=3,
        default=None,
        metavar=("X", "Y", "Z"),
        help="constant tracker bias in mm, camera frame (default: none)",
    )
    parser.add_argument(
        "--dropout",
        type=finite_float,
        default=defaults.dropout_rate,
        help="fraction of marker samples lost, in bursts (default: %(default)s)",
    )
    parser.add_argument(
        "--outliers",
        type=finite_float,
        default=defaults.outlier_rate,
        help="fraction of marker samples with a 5-50 mm gross error (default: %(default)s)",
    )
    parser.add_argument(
        "--delay",
        type=finite_float,
        default=defaults.delay_s,
        help="joint-stream delay in s: a joint sample stamped t happened at tracker time t + delay "
        "(default: %(default)s)",
    )
    parser.add_argument(
        "--gaps",
        type=int,
        default=defaults.joint_gap_count,
        help="joint-feedback gaps (default: %(default)s)",
    )
    parser.add_argument(
        "--max-gap",
        type=finite_float,
        default=defaults.max_joint_gap_s,
        help="longest joint-feedback gap in s (default: %(default)s)",
    )
    parser.add_argument(
        "--joint-rate",
        type=finite_float,
        default=defaults.joint_rate_hz,
        help="joint feedback rate in Hz (default: %(default)s)",
    )
    parser.add_argument(
        "--tracker-rate",
        type=finite_float,
        default=defaults.tracker_rate_hz,
        help="tracker frame rate in Hz (default: %(default)s)",
    )


def _add_true_robot_arguments(parser: argparse.ArgumentParser,
                              defaults: SimulationSettings) -> None:
    """How far the hidden true robot's DH values are from the nominal ones."""
    parser.add_argument(
        "--length-tolerance-mm",
        type=finite_float,
        default=defaults.length_tolerance_m * 1e3,
        help="DH length errors of the true robot, +- mm (default: %(default)s)",
    )
    parser.add_argument(
        "--angle-tolerance-deg",
        type=finite_float,
        default=math.degrees(defaults.angle_tolerance_rad),
        help="DH angle errors of the true robot, +- degrees (default: %(default).2f)",
    )


def run_simulate(args: argparse.Namespace) -> int:
    from ..atomic_output import check_output_directory, output_directory
    from ..measurement.simulator import estimated_memory_bytes, simulate_dataset

    settings = SimulationSettings(
        seed=args.seed,
        sequence=args.sequence,
        marker_count=args.markers,
        pose_count=args.poses,
        noise_m=args.noise_mm * 1e-3,
        bias_m=tuple(b * 1e-3 for b in args.bias_mm) if args.bias_mm else (0.0, 0.0, 0.0),
        dropout_rate=args.dropout,
        outlier_rate=args.outliers,
        delay_s=args.delay,
        joint_gap_count=args.gaps,
        max_joint_gap_s=args.max_gap,
        joint_rate_hz=args.joint_rate,
        tracker_rate_hz=args.tracker_rate,
        length_tolerance_m=args.length_tolerance_mm * 1e-3,
        angle_tolerance_rad=math.radians(args.angle_tolerance_deg),
        **physics_settings(args),
    )
    check_output_directory(args.output, args.force, [args.model])
    model = model_from_args(args)
    _check_memory(estimated_memory_bytes(settings, model))
    simulated = simulate_dataset(settings, model)
    with output_directory(args.output, args.force, [args.model]) as staging:
        simulated.write(staging)
    path = Path(args.output)
    print(
        f"wrote {path}: {len(simulated.joints)} joint samples, {len(simulated.tracker)} tracker "
        "frames x "
        f"{settings.marker_count} markers, {simulated.trajectory.duration:.1f} s "
        f"{settings.sequence} run "
        f"(ground truth in {path / 'truth.json'}); true robot: {physics_summary(settings)}"
    )
    return 0


MEMORY_FRACTION = 0.5
"""``simulate`` refuses a run whose estimated peak memory exceeds this fraction of the machine's
RAM."""


def _physical_memory_bytes() -> int | None:
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):
        return None


def _check_memory(needed: int) -> None:
    """Refuse (one line, before allocating anything) a simulation that would not fit in memory."""
    total = _physical_memory_bytes()
    if total is not None and needed > MEMORY_FRACTION * total:
        raise CliError(
            f"this simulation would need about {needed / 1e9:.1f} GB, more than "
            f"{MEMORY_FRACTION:.0%} "
            f"of this machine's {total / 1e9:.1f} GB: lower --joint-rate, --tracker-rate or "
            "--markers"
        )
