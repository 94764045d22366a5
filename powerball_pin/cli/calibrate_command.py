"""``powerball calibrate``: calibrate from a dataset directory or a joint log and a tracker log.

    powerball calibrate DATASET_DIR -o OUT
    powerball calibrate --joints joints.csv --tracker tracker.csv -o OUT [--delay 0]
    powerball calibrate --joints joints.csv|run.bag
                        --tracker take.csv|trial.csv|run.tsv|run.c3d|points.csv
                        [--tracker-format motive|vicon|qualisys|c3d|points|csv]
                        [--markers A,B,C] -o OUT

Without ``--delay`` the joint-to-tracker delay is estimated (synchronisation
module); ``--delay 0`` skips it (static poses at matching timestamps). Writes
the calibrated model file, URDF, report.json and plots to OUT. The calibration
then refines a residual delay from the joint velocities unless
``--no-delay-refinement``.

Printing: on a terminal one progress line on stderr, redrawn in place with the
current step or iteration (nothing on stderr when it is a file or pipe, or with
``--quiet``); a summary of at most a dozen lines on stdout
(``calibration.summary.terminal_summary_lines`` and the files written); every step
and iteration, with the seconds since the start, and the full summary (standard
deviations of the DH changes, every warning) in ``OUT/calibrate.log``.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from . import CliError
from .arguments import add_force_argument, finite_float
from .progress import LoggedProgress
from .recording_arguments import add_recording_arguments, read_recordings, select_markers

LOG_FILE = "calibrate.log"


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "calibrate",
        help="calibrate DH values, camera pose and marker offsets from tracked markers",
        description="Circle Point Analysis / Kabsch start, identifiability, Levenberg-Marquardt "
                    "with the analytic "
        "Jacobian; writes model_calibrated.yaml, robot_calibrated.urdf, report.json and PNG plots.",
    )
    parser.add_argument(
        "dataset",
        nargs="?",
        metavar="DATASET_DIR",
        help="dataset directory (powerball simulate -o)",
    )
    add_recording_arguments(parser)
    parser.add_argument(
        "--model",
        metavar="FILE",
        default=None,
        help="nominal model file (default: the dataset's model_nominal.yaml, else the embedded "
        "Powerball LWA 4P)",
    )
    parser.add_argument(
        "-o",
        "--output",
        metavar="DIR",
        required=True,
        help="output directory: must be new or empty (or --force); written whole or not at all",
    )
    add_force_argument(parser)
    _add_fit_arguments(parser)
    _add_term_arguments(parser)
    parser.add_argument(
        "--threads",
        type=int,
        default=1,
        metavar="N",
        help="BLAS threads for the calibration (default 1: the matrices are small and more threads "
        "oversubscribe a shared machine; 0 = the libraries' default)",
    )
    parser.add_argument(
        "--pose-tolerance",
        type=finite_float,
        default=None,
        metavar="ANGLE",
        help="rows whose joint angles agree within this on every joint are one pose (repeated "
        "readings: one group of the selection and the held-out split), in the joint log's "
        "--angle-unit (default 1e-4 rad)",
    )
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    parser.add_argument(
        "--quiet",
        action="store_true",
        help="no progress line (shown in place on a terminal only; every step and iteration is "
        f"in OUT/{LOG_FILE} either way)",
    )
    parser.set_defaults(func=run_calibrate)


def _add_fit_arguments(parser: argparse.ArgumentParser) -> None:
    """The delay, the loss, the start, the held-out split and the fixed parameters."""
    parser.add_argument(
        "--delay",
        type=finite_float,
        metavar="SECONDS",
        default=None,
        help="joint-to-tracker delay in seconds (a joint sample stamped t happened at tracker time "
        "t + delay); default: estimated; 0 for static poses. A residual delay is then refined "
        "in the calibration (see --no-delay-refinement)",
    )
    parser.add_argument(
        "--max-delay",
        type=finite_float,
        metavar="SECONDS",
        default=10.0,
        help="delay search range +-SECONDS when --delay is not given (default 10)",
    )
    parser.add_argument(
        "--accept-large-changes",
        action="store_true",
        help="write the result even when DH values moved further from nominal than a well-built "
        "arm allows (5 cm, 5 deg); by default such a calibration is refused",
    )
    parser.add_argument(
        "--loss",
        default="soft_l1",
        choices=("linear", "soft_l1", "huber", "cauchy", "arctan"),
        help="robust loss (default soft_l1; linear = plain least squares)",
    )
    parser.add_argument(
        "--f-scale",
        type=finite_float,
        metavar="METRES",
        default=None,
        help="robust loss scale (default: 3 x the robust noise estimate)",
    )
    parser.add_argument(
        "--start",
        choices=("auto", "cpa", "kabsch"),
        default="auto",
        help="camera alignment: Circle Point Analysis, Kabsch, or auto (CPA when joints 1 and 2 "
        "each moved alone)",
    )
    parser.add_argument(
        "--holdout",
        type=finite_float,
        default=0.2,
        metavar="FRACTION",
        help="fraction of time blocks held out for validation (default 0.2)",
    )
    parser.add_argument(
        "--fix",
        action="append",
        default=[],
        metavar="NAME",
        help="keep a parameter at its start value (e.g. marker_1_x or d_3); repeatable",
    )
    parser.add_argument(
        "--no-delay-refinement",
        action="store_true",
        help="do not estimate a residual joint-to-tracker delay in the calibration (by default it "
             "is "
        "estimated when the samples have joint velocities)",
    )


def _add_term_arguments(parser: argparse.ArgumentParser) -> None:
    """The physical terms beyond the geometry: compliance, beta, harmonics."""
    parser.add_argument(
        "--compliance",
        default="auto",
        metavar="auto|none|all|JOINT[,JOINT...]",
        type=compliance_choice,
        help="joint compliance under gravity (q_eff = q - c g(q)): auto (default) keeps it only if "
        "it lowers the held-out error of whole poses (leave-one-pose-out) beyond noise; none; all "
        "joints whose gravity torque varies; or the listed joints, e.g. 2,3",
    )
    parser.add_argument(
        "--beta",
        default="auto",
        choices=("auto", "none", "on"),
        help="Hayati beta where consecutive axes are within 1 deg of parallel: auto (default, kept "
        "only on cross-validated evidence), none, on",
    )
    parser.add_argument(
        "--harmonics",
        default="none",
        metavar="auto|none|all|JOINT[,JOINT...]",
        type=compliance_choice,
        help="joint-angle harmonic errors s_j sin q_j + c_j cos q_j (gear/encoder eccentricity): "
        "none (default); auto keeps a joint's pair only on cross-validated evidence; all; or the "
        "listed joints, e.g. 4",
    )


def _pose_tolerance(args: argparse.Namespace) -> float:
    """``pose_tolerance`` in rad from ``--pose-tolerance`` in the joint log's angle unit."""
    from ..calibration.pose_groups import POSE_TOLERANCE

    if args.pose_tolerance is None:
        return POSE_TOLERANCE
    scale = np.pi / 180.0 if getattr(args, "angle_unit", "rad") == "deg" else 1.0
    return float(args.pose_tolerance * scale)


def compliance_choice(text: str) -> str | tuple[int, ...]:
    """``auto``, ``none``, ``all`` or comma-separated joint numbers 1..6."""
    if text in ("auto", "none", "all"):
        return text
    try:
        joints = tuple(int(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected auto, none, all or joint numbers like 2,3, got {text!r}"
        ) from None
    if not joints or any(j < 1 or j > 6 for j in joints):
        raise argparse.ArgumentTypeError(f"joint numbers must be 1..6, got {text!r}")
    return joints


def run_calibrate(args: argparse.Namespace) -> int:
    """``powerball calibrate``: read, synchronise, calibrate, write; BLAS limited to ``--threads``
    throughout (the delay search's long dot products oversubscribed a shared machine too)."""
    if args.threads < 0:
        raise CliError(
            f"--threads must be 0 (library default) or a positive count, got {args.threads}"
        )
    if args.threads == 0:
        return _calibrate_command(args)
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=args.threads):
        return _calibrate_command(args)


def _calibrate_command(args: argparse.Namespace) -> int:
    say = LoggedProgress("calibrate", args.quiet)  # every line to calibrate.log, one shown
    workers = None
    if not args.no_plots:  # forked now: Matplotlib is imported while the data are calibrated
        from ..calibration.plot_jobs import PlotWorkers

        workers = PlotWorkers()
    try:
        return _calibrate_logged(args, say, workers)
    finally:
        if workers is not None:
            workers.close()
        say.close()


def _read_inputs(args: argparse.Namespace, say: LoggedProgress) -> tuple:
    """(joints, tracker, nominal model, static poses?, source) from a dataset directory or from
    --joints and --tracker."""
    from ..measurement.dataset import load_dataset
    from ..model.model_file import load_model

    if args.dataset and (args.joints or args.tracker):
        raise CliError("give either DATASET_DIR or --joints and --tracker, not both")
    static = False
    source: dict = {}
    if args.dataset:
        dataset = load_dataset(
            args.dataset, angle_unit=args.angle_unit, length_unit=args.length_unit or "m"
        )
        joints, tracker = dataset.joints, dataset.tracker
        tracker = select_markers(args, tracker, Path(args.dataset) / "tracker.csv")
        nominal = load_model(args.model) if args.model else dataset.nominal_model()
        static = dataset.static_poses
        source = {"dataset": str(Path(args.dataset)), "sequence": dataset.metadata.get("sequence")}
    else:
        recordings = read_recordings(args, say, max_delay_s=args.max_delay)
        joints, tracker, static, source = (
            recordings.joints,
            recordings.tracker,
            recordings.static,
            recordings.source,
        )
        nominal = load_model(args.model)
    return joints, tracker, nominal, static, source


def _delay(args: argparse.Namespace, joints, tracker, nominal, static: bool,
           say: LoggedProgress) -> float:
    """The joint-to-tracker delay (s): --delay, 0 for static poses, else estimated (and refused
    when the estimate is not reliable)."""
    from ..measurement.synchronisation import estimate_delay

    delay = args.delay
    if delay is None:
        if (
            not static
            and len(joints) == len(tracker)
            and np.array_equal(joints.timestamps_ns, tracker.timestamps_ns)
        ):
            static = True
            say("joint and tracker timestamps match one to one: static poses")
        if static:
            delay = 0.0
            say("static-pose data: delay 0")
        else:
            say(f"estimating the joint-to-tracker delay (search +-{args.max_delay:g} s)")
            estimate = estimate_delay(joints, tracker, max_delay_s=args.max_delay, model=nominal)
            delay = estimate.delay_s
            say(estimate.summary())
            if not estimate.reliable:
                raise CliError(
                    f"the delay estimate {delay:.3f} s is not reliable "
                    f"({'; '.join(estimate.warnings)}); "
                    "pass --delay SECONDS, a larger --max-delay, or --delay 0 for static poses"
                )
    return delay


def _calibrate_logged(args: argparse.Namespace, say: LoggedProgress, plot_workers: Any) -> int:
    from ..atomic_output import check_output_directory, output_directory
    from ..calibration.from_logs import calibrate_logs
    from ..calibration.pipeline import CalibrationOptions
    from ..calibration.report import write_outputs
    from ..calibration.summary import summary_lines, terminal_summary_lines

    joints, tracker, nominal, static, source = _read_inputs(args, say)
    inputs = [
        args.dataset,
        getattr(args, "joints", None),
        getattr(args, "tracker", None),
        args.model,
    ]
    check_output_directory(args.output, args.force, inputs)  # before the fit, not after it
    delay = _delay(args, joints, tracker, nominal, static, say)
    options = CalibrationOptions(
        loss=args.loss,
        f_scale=args.f_scale,
        start=args.start,
        holdout_fraction=args.holdout,
        fixed=tuple(args.fix),
        estimate_delay=not args.no_delay_refinement,
        compliance=args.compliance,
        beta=args.beta,
        harmonics=args.harmonics,
        threads=None if args.threads == 0 else args.threads,
        pose_tolerance=_pose_tolerance(args),
    )
    calibration = calibrate_logs(joints, tracker, nominal, delay, options, progress=say)
    result, samples, delay = calibration.result, calibration.samples, calibration.delay_s
    if result.implausible and not args.accept_large_changes:
        raise CliError(
            "calibration refused, nothing written: "
            + "; ".join(result.implausible)
            + ". A well-built arm does not move that far from nominal: check the delay, the units "
              "and "
            "the nominal model (or pass --accept-large-changes)"
        )
    summary = summary_lines(result)
    with output_directory(args.output, args.force, inputs) as staging:
        paths = write_outputs(
            result,
            staging,
            delay_s=delay,
            sample_summary=samples.summary,
            source=source,
            plots=not args.no_plots,
            plot_workers=plot_workers,
        )
        say.add(["", "summary:", *summary])
        paths["log"] = say.write(staging / LOG_FILE)
    say.close()
    for line in terminal_summary_lines(result, LOG_FILE):
        print(line)
    print(f"wrote {', '.join(p.name for p in paths.values())} to {args.output} "
          f"(every step and iteration in {LOG_FILE})")
    return 0
