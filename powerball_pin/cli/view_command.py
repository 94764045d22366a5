"""``powerball view ik``, ``view calibration`` and ``view plan``: browser views with Meshcat.

``--html FILE`` writes a self-contained static page (no server, no
network); without it the view is served live by a Meshcat server on
127.0.0.1 (``--host`` to change it, with a warning) until Ctrl-C, SIGTERM or
SIGHUP, and the server ends with the command (``--no-open`` to not start a browser).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import CliError
from .arguments import (
    DH_FLANGE,
    add_model_argument,
    add_pose_arguments,
    check_frame,
    check_previous,
    finite_float,
    model_from_args,
    pose_from_args,
)
from .progress import Progress

CALIBRATION_NODES = (
    "measured",
    "nominal",
    "calibrated",
    "errors",
    "axes",
    "arm",
    "arm_deflected",
    "track_labels",
    "legend",
    "floor",
)


def register(subparsers: argparse._SubParsersAction) -> None:
    view = subparsers.add_parser(
        "view", help="browser views (Meshcat): IK solutions, calibration tracks"
    )
    views = view.add_subparsers(dest="view", metavar="VIEW")
    views.required = True

    ik = views.add_parser("ik", help="every IK solution of a pose, labelled with its topology code")
    add_pose_arguments(ik)
    add_model_argument(ik)
    ik.add_argument(
        "--frame", default=DH_FLANGE,
        help="frame whose pose is the target (default: dh_flange, DH frame 6; 'flange' is "
             "refused: it follows REP 199 now)",
    )
    ik.add_argument(
        "--previous",
        nargs=6,
        type=finite_float,
        metavar="Q",
        help="previous configuration q1..q6 (rad): its nearest solution is highlighted",
    )
    _add_output_arguments(ik)
    ik.set_defaults(func=run_view_ik)

    calibration = views.add_parser(
        "calibration", help="measured vs nominal and calibrated marker tracks"
    )
    calibration.add_argument(
        "directory", metavar="DIR", help="output directory of powerball calibrate, with samples.npz"
    )
    calibration.add_argument(
        "--magnify",
        "--residual-scale",
        type=finite_float,
        default=None,
        metavar="K",
        help="draw the error vectors K times their length (default: a 1-2-5 factor that draws "
        "the median errors at a few %% of the scene; shown in the legend)",
    )
    calibration.add_argument(
        "--error-min",
        "--residual-min",
        type=finite_float,
        default=0.0,
        metavar="MM",
        help="draw only error vectors at least this long (millimetres, default 0: all)",
    )
    calibration.add_argument(
        "--deflection-magnify",
        type=finite_float,
        default=None,
        metavar="K",
        help="a calibrated model with joint compliance: draw its arm deflected under gravity with "
        "the deflection K times magnified (default: a 1-2-5 factor, shown in the legend)",
    )
    calibration.add_argument(
        "--color-by",
        choices=("calibrated", "nominal"),
        default="calibrated",
        help="error that colours the measured points (default: calibrated)",
    )
    calibration.add_argument(
        "--hide",
        action="append",
        default=[],
        choices=CALIBRATION_NODES,
        metavar="NODE",
        help="start with this scene node hidden (a toggle in the viewer's controls): "
        f"{', '.join(CALIBRATION_NODES)}; repeatable",
    )
    calibration.add_argument("--no-animation", action="store_true", help="do not animate the arm")
    _add_output_arguments(calibration)
    calibration.set_defaults(func=run_view_calibration)

    plan = views.add_parser("plan", help="the poses of a powerball plan directory")
    plan.add_argument("directory", metavar="DIR", help="output directory of powerball plan")
    add_model_argument(plan)
    _add_output_arguments(plan)
    plan.set_defaults(func=run_view_plan)


def _add_output_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--html", metavar="FILE", help="write a self-contained static HTML page and exit"
    )
    parser.add_argument("--no-open", action="store_true", help="live view: do not open a browser")
    parser.add_argument(
        "--host",
        default="127.0.0.1",
        help="live view: address the server listens on (default 127.0.0.1, this machine only; "
        "any other address is reachable by others and is announced with a warning)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")


def _viewer(args: argparse.Namespace):
    if args.html:
        from ..visualization.static_html import RecordingWindow

        return RecordingWindow().visualizer()
    from ..visualization.server import start_viewer

    return start_viewer(args.host)


def _check_html_target(args: argparse.Namespace, inputs: list) -> None:
    """``--html`` must not overwrite a file the view reads (the model file, the calibration's
    files)."""
    if args.html:
        from ..atomic_output import check_not_input

        check_not_input(args.html, inputs)


def _finish(args: argparse.Namespace, viewer, title: str) -> int:
    if args.html:
        Progress(f"view {args.view}", args.quiet).stage(f"writing {args.html}")
        path = viewer.window.write_html(args.html, title)
        print(
            f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB, self-contained; open it in a "
            "browser)"
        )
        return 0
    from ..visualization.server import serve_until_interrupted

    serve_until_interrupted(viewer, open_browser=not args.no_open)
    return 0


def run_view_ik(args: argparse.Namespace) -> int:
    from ..ik import solve_ik
    from ..visualization.ik_view import draw_ik_solutions

    _check_html_target(args, [args.model])
    progress = Progress("view ik", args.quiet)
    model = model_from_args(args)
    target = pose_from_args(args)
    check_previous(args.previous, model)
    result = solve_ik(model, target, frame=check_frame(args.frame), previous=args.previous)
    progress.stage(f"drawing the {len(result.all_solutions)} solutions")
    found = {s.topology for s in result.all_solutions}
    if not found:
        print(f"no IK solution: {result.reason}", file=sys.stderr)
    viewer = _viewer(args)
    scene = draw_ik_solutions(viewer, model, result, target)
    for code, cell in scene.cells.items():
        print(f"{code}: {cell.state}: {cell.note}")
    return _finish(args, viewer, f"IK solutions ({model.name})")


def run_view_calibration(args: argparse.Namespace) -> int:
    from ..visualization.calibration_files import load_calibration_view_data
    from ..visualization.calibration_view import draw_calibration

    if args.error_min < 0:
        raise CliError(f"--error-min must be >= 0 mm, got {args.error_min}")
    if args.magnify is not None and args.magnify <= 0:
        raise CliError(f"--magnify must be positive, got {args.magnify}")
    if args.deflection_magnify is not None and args.deflection_magnify <= 0:
        raise CliError(f"--deflection-magnify must be positive, got {args.deflection_magnify}")
    directory = Path(args.directory)
    _check_html_target(
        args, [p for p in directory.iterdir() if p.suffix != ".html"] if directory.is_dir() else []
    )
    progress = Progress("view calibration", args.quiet)
    data = load_calibration_view_data(args.directory)
    progress.stage(f"drawing {data.sample_count} samples")
    viewer = _viewer(args)
    scene = draw_calibration(viewer, data, magnify=args.magnify, error_min=args.error_min * 1e-3,
                             color_by=args.color_by, animate=not args.no_animation,
                             deflection_magnify=args.deflection_magnify, hidden=args.hide)
    print(
        f"{data.sample_count} samples ({int(data.seen.sum())} marker positions, "
        f"{len(data.marker_names)} markers)"
    )
    print(
        f"RMS error: {data.rms_error('nominal') * 1e3:.3f} mm nominal -> "
        f"{data.rms_error('calibrated') * 1e3:.3f} mm "
        "calibrated (nominal: camera and markers fitted with the nominal DH values, as powerball "
        "calibrate)"
    )
    print(
        f"error vectors x{scene.magnify:g}: {scene.error_vectors['nominal']} to nominal, "
        f"{scene.error_vectors['calibrated']} to calibrated (>= {args.error_min:g} mm"
        + (f", {sum(scene.capped_vectors.values())} capped at {scene.vector_cap_m:.2f} m"
           if any(scene.capped_vectors.values()) else "")
        + "); "
        + (f"tracks in {scene.track_pieces} pieces" if scene.tracks_drawn
           else "static poses: no tracks")
        + f"; CPA axes {list(scene.axes)}"
    )
    if (scene.deflection_magnify is not None and scene.max_flange_sag_m is not None
            and "arm_deflected" not in scene.hidden):  # set together
        print(f"arm under gravity drawn x{scene.deflection_magnify:g} (largest flange sag "
              f"{scene.max_flange_sag_m * 1e3:.3f} mm)")
    return _finish(args, viewer, f"calibration ({data.calibrated.name})")


def run_view_plan(args: argparse.Namespace) -> int:
    from ..planning.plan_files import load_plan_view
    from ..visualization.plan_view import draw_plan

    directory = Path(args.directory)
    _check_html_target(
        args, [p for p in directory.iterdir() if p.suffix != ".html"] if directory.is_dir() else []
    )
    plan = load_plan_view(directory)
    model = model_from_args(args)
    Progress("view plan", args.quiet).stage(f"drawing {plan.poses.shape[0]} poses")
    viewer = _viewer(args)
    tracker = plan.tracker
    scene = draw_plan(viewer, model, plan.poses, plan.marker_offsets,
                      None if tracker is None else tracker.position,
                      None if tracker is None else tracker.look_at,
                      None if tracker is None else tracker.cone_half_angle, plan.workspace)
    print(f"{len(scene.pose_paths)} poses" + (", tracker and view cone" if scene.tracker else "")
          + (", workspace box" if scene.workspace else ""))
    return _finish(args, viewer, f"measurement plan ({model.name})")
