"""``powerball import urdf``: a model file from a vendor URDF."""

from __future__ import annotations

import argparse
import sys


def register(subparsers: argparse._SubParsersAction) -> None:
    command = subparsers.add_parser(
        "import", help="make a model file from another description (a URDF)"
    )
    kinds = command.add_subparsers(dest="kind", metavar="KIND")
    kinds.required = True
    urdf = kinds.add_parser(
        "urdf",
        help="the 6R chain of a URDF as a standard-DH model file (FK equal to the URDF's)",
        description="Reads a URDF (no xacro: run xacro first), finds the chain of six revolute "
        "joints from --base to --tip and writes it as a model file: DH table with theta "
        "offsets for the URDF's zero, base transform, the links fixed to the last link as "
        "frames, limits, masses. Prints what it could not keep.",
    )
    urdf.add_argument("urdf", metavar="FILE", help="URDF file")
    urdf.add_argument("--base", metavar="LINK", help="base link (default: the root link)")
    urdf.add_argument(
        "--tip", metavar="LINK", help="last link (default: the child of the sixth revolute joint)"
    )
    urdf.add_argument("--name", help="model name (default: the URDF robot's)")
    urdf.add_argument("-o", "--output", metavar="FILE", required=True, help="model file to write")
    urdf.set_defaults(func=run_import_urdf)


def run_import_urdf(args: argparse.Namespace) -> int:
    from ..atomic_output import write_text_atomic
    from ..export.urdf_import import model_from_urdf
    from ..model.model_file import model_to_yaml

    imported = model_from_urdf(args.urdf, args.base, args.tip, args.name)
    header = (
        f"imported from {args.urdf} (base {imported.base_link}, tip {imported.tip_link}) by "
        "powerball import urdf\n" + "\n".join(imported.notes)
    )
    write_text_atomic(args.output, model_to_yaml(imported.model, header), inputs=[args.urdf])
    for note in imported.notes:
        print(f"note: {note}", file=sys.stderr)
    print(f"{imported.model.name}: 6 joints from {imported.base_link} to {imported.tip_link}, "
          f"{len(imported.model.frames)} frames on dh_flange (DH frame 6); model file "
          f"{args.output}")
    return 0
