"""``powerball export FORMAT [--model FILE] -o PATH``: a thin layer over
:mod:`powerball_pin.export`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import CliError
from .arguments import add_model_argument, model_from_args

FORMATS = ("urdf", "mjcf", "ros-package", "dh", "opw", "eds")
# = export.ros_package.MOCK_HARDWARE (not imported: keeps --help light)
MOCK_HARDWARE = "mock_components/GenericSystem"


def register(subparsers: argparse._SubParsersAction) -> None:
    export = subparsers.add_parser(
        "export",
        help="export a model to URDF, MuJoCo MJCF, a ROS package, DH CSV/JSON or OPW parameters; "
        "the drives' CANopen EDS",
        description="Export a model file (nominal or calibrated). Formats: urdf (FILE), mjcf "
                    "(FILE), "
        "ros-package (DIR), dh (FILE.csv, FILE.json, or a DIR getting dh_parameters.csv and "
        ".json), "
        "opw (FILE.yaml), eds (FILE.eds: the CANopen object dictionary of one drive module, "
        "COB-IDs relative to "
        "$NODEID; --model is not used). Units: metres, radians.",
    )
    export.add_argument("format", choices=FORMATS, help="output format")
    add_model_argument(export)
    export.add_argument(
        "-o", "--output", metavar="PATH", required=True, help="output file or directory"
    )
    export.add_argument(
        "--no-frames",
        action="store_true",
        help="urdf/mjcf/ros-package: leave out the model's marker/tool frames",
    )
    export.add_argument(
        "--with-camera",
        metavar="FILE-or-MATRIX",
        help="urdf/mjcf/ros-package: add a fixed 'camera' link; a YAML/JSON pose file, a "
        "calibration report with transform_camera_to_world (or _to_base), or 16 numbers "
        "(row-major T_camera_to_world, metres)",
    )
    export.add_argument(
        "--with-markers",
        metavar="REPORT",
        help="urdf/mjcf/ros-package: add the markers a calibration estimated as fixed links under "
        "flange (marker_offsets_in_flange of powerball calibrate's report.json, metres)",
    )
    export.add_argument(
        "--package-name",
        "--name",
        dest="package_name",
        help="ros-package: package name (default: the output directory's name; when it differs, "
        "the package is created inside the output directory)",
    )
    export.add_argument(
        "--ros2-control",
        nargs="?",
        const=MOCK_HARDWARE,
        metavar="PLUGIN",
        help="ros-package: add a <ros2_control> system block to the URDF with this hardware plugin "
        f"(default when given without a value: {MOCK_HARDWARE})",
    )
    export.add_argument(
        "--moveit", action="store_true",
        help="ros-package: add a MoveIt 2 configuration (SRDF with sampled collision pairs, "
        "kinematics.yaml, ros2_controllers.yaml, a mock-hardware launch file); implies "
        "--ros2-control",
    )
    export.add_argument(
        "--maintainer", help="ros-package: maintainer name (default: powerball-pin export)"
    )
    export.add_argument(
        "--maintainer-email",
        help="ros-package: maintainer e-mail (default: maintainer@example.com)",
    )
    export.add_argument(
        "--license", default="BSD-3-Clause", help="ros-package: license (default BSD-3-Clause)"
    )
    export.add_argument(
        "--force",
        action="store_true",
        help="ros-package, dh DIR: replace a non-empty output directory whole (default: refuse it)",
    )
    export.add_argument(
        "--approximate",
        action="store_true",
        help="opw: write the nearest OPW parameters for a model OPW cannot represent (a "
             "gauge-fixed "
        "fit: c1, c4 and the offsets stay the arm's), with warnings listing what was dropped and "
        "the flange error of the opw_kinematics_* keys alone and with the base/tool transforms; "
        "urdf, mjcf, ros-package, opw: drop joint-angle harmonic errors (which they cannot hold), "
        "with a warning stating the flange error that costs",
    )
    export.set_defaults(func=run_export)


def _frame_options_used(args: argparse.Namespace) -> bool:
    return bool(args.no_frames or args.with_camera or args.with_markers)


def run_export(args: argparse.Namespace) -> int:
    if args.format == "eds":
        return _export_eds(args)
    from ..atomic_output import check_not_input, output_directory
    from ..export.dh_csv import write_dh_csv
    from ..export.dh_json import write_dh_json
    from ..export.opw import write_opw
    from ..export.urdf_export import camera_from_argument, write_urdf

    model = model_from_args(args)
    output = Path(args.output)
    camera = camera_from_argument(args.with_camera) if args.with_camera else None
    include_frames = not args.no_frames
    if args.format in ("dh", "opw") and _frame_options_used(args):
        raise CliError(
            f"--no-frames, --with-camera and --with-markers apply to urdf, mjcf and ros-package, "
            f"not {args.format}"
        )
    if args.with_markers:
        if args.no_frames:
            raise CliError("--with-markers adds frames; it does not go with --no-frames")
        from ..export.urdf_export import marker_frames_from_file, with_marker_frames

        model = with_marker_frames(model, marker_frames_from_file(args.with_markers))
    if args.ros2_control and args.format != "ros-package":
        raise CliError("--ros2-control applies to the ros-package format only")
    if args.moveit and args.format != "ros-package":
        raise CliError("--moveit applies to the ros-package format only")
    if args.approximate and args.format == "dh":
        raise CliError("--approximate applies to opw, urdf, mjcf and ros-package, not dh")
    if args.approximate and args.format != "opw":  # opw drops them itself, into its warnings
        from ..export.harmonic_support import without_harmonics

        model, dropped = without_harmonics(model)
        if dropped:
            print(f"warning: {dropped}", file=sys.stderr)
    check_not_input(output, [args.model])
    if args.format == "urdf":
        write_urdf(model, output, include_frames, camera)
        print(f"wrote {output}")
    elif args.format == "mjcf":
        from ..export.mjcf import write_mjcf

        exported = write_mjcf(model, output, include_frames, camera)
        print(f"wrote {output}")
        for note in exported.notes:
            print(f"note: {note}", file=sys.stderr)
    elif args.format == "ros-package":
        from ..export.ros_package import DEFAULT_EMAIL, DEFAULT_MAINTAINER, write_ros_package

        maintainer = DEFAULT_MAINTAINER if args.maintainer is None else args.maintainer
        email = DEFAULT_EMAIL if args.maintainer_email is None else args.maintainer_email
        files = write_ros_package(model, output, args.package_name, include_frames, camera,
                                  maintainer, email, args.license, overwrite=args.force,
                                  ros2_control=args.ros2_control, moveit=args.moveit)
        print(f"wrote ROS 2 (ament_cmake) package {files[0].parent} ({len(files)} files)")
    elif args.format == "dh":
        suffix = output.suffix.lower()
        if suffix == ".csv":
            paths = [write_dh_csv(model, output)]
        elif suffix == ".json":
            paths = [write_dh_json(model, output)]
        elif suffix:
            raise CliError(f"dh output {output}: use a .csv or .json file, or a directory for both")
        else:
            with output_directory(output, args.force, [args.model]) as staging:
                write_dh_csv(model, staging / "dh_parameters.csv")
                write_dh_json(model, staging / "dh_parameters.json")
            paths = [output / "dh_parameters.csv", output / "dh_parameters.json"]
        print("wrote " + ", ".join(str(p) for p in paths))
    else:
        params = write_opw(model, output, approximate=args.approximate)
        print(f"wrote {output}")
        for warning in params.dropped:
            print(f"warning: {warning}", file=sys.stderr)
    return 0


def _export_eds(args: argparse.Namespace) -> int:
    from ..can.object_dictionary import drive_object_dictionary
    from ..export.eds import write_eds

    if _frame_options_used(args) or args.approximate:
        raise CliError(
            "--no-frames, --with-camera, --with-markers and --approximate do not apply to eds"
        )
    path = write_eds(
        drive_object_dictionary(1),
        args.output,
        product_name="Powerball LWA 4P drive module",
        vendor_name="SCHUNK",
        description="Object dictionary of one Powerball drive module as "
        "powerball-pin uses it (CiA 301 + CiA 402 subset)",
    )
    print(f"wrote {path}")
    return 0
