"""``powerball urdf`` and ``powerball fk``."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from . import CliError
from .arguments import (
    DH_FLANGE,
    add_model_argument,
    check_frame,
    finite_float,
    model_from_args,
    strict_json,
)


def register(subparsers: argparse._SubParsersAction) -> None:
    urdf = subparsers.add_parser("urdf", help="write the URDF generated from a model file")
    add_model_argument(urdf)
    urdf.add_argument("-o", "--output", metavar="FILE", help="output file (default: stdout)")
    urdf.set_defaults(func=run_urdf)

    fk = subparsers.add_parser(
        "fk", help="forward kinematics: pose of a frame (radians in, metres out)"
    )
    fk.add_argument(
        "q", nargs="*", type=finite_float, metavar="Q", help="six joint angles q1..q6 in radians"
    )
    add_model_argument(fk)
    fk.add_argument(
        "--frame", default=DH_FLANGE,
        help="frame name: world, base_link, base, link_1..link_6, dh_flange (DH frame 6), tool0 "
             "or a fixed frame of the model file (default: dh_flange; 'flange' is refused: it "
             "follows REP 199 now, see docs/model.md)",
    )
    fk.add_argument("--json", action="store_true", help="print JSON instead of a matrix")
    fk.add_argument(
        "--deflected",
        action="store_true",
        help="the pose as the arm stands: FK at q + h(q) - C g(q) with the model's joint "
             "compliances, inertials and joint-angle harmonic errors h",
    )
    fk.set_defaults(func=run_fk)


def run_urdf(args: argparse.Namespace) -> int:
    from ..atomic_output import write_text_atomic
    from ..export.harmonic_support import check_representable
    from ..model.urdf import urdf_from_model

    model = model_from_args(args)
    check_representable(model, "a URDF (powerball export urdf --approximate)")
    text = urdf_from_model(model)
    if args.output:
        write_text_atomic(args.output, text, inputs=[args.model])
    else:
        sys.stdout.write(text)
    return 0


def run_fk(args: argparse.Namespace) -> int:
    from ..model.dh_kinematics import frame_attachment
    from ..model.kinematics import Kinematics
    from ..number_format import fixed

    model = model_from_args(args)
    # an unknown frame: one line listing the known ones; 'flange': one line naming dh_flange
    frame_attachment(model, check_frame(args.frame))
    if len(args.q) != model.dof:
        raise CliError(
            f"expected {model.dof} joint angles q1..q{model.dof} in radians, got {len(args.q)}"
        )
    lower, upper = model.joint_limits()
    for i, value in enumerate(args.q):
        if not lower[i] <= value <= upper[i]:
            hint = " (degrees? the command takes radians)" if abs(value) > 2 * np.pi else ""
            print(f"powerball fk: warning: q{i + 1} = {value:g} rad is outside the joint limits "
                  f"[{lower[i]:.4f}, {upper[i]:.4f}]{hint}", file=sys.stderr)
    kinematics = Kinematics(model)
    pose = kinematics.transform_frame_to_world(
        np.array(args.q), args.frame, deflected=args.deflected
    )
    if args.deflected and not np.any(model.compliances()) and not model.has_harmonics:
        print(
            "powerball fk: warning: --deflected on a model without joint compliance or harmonic "
            "errors changes nothing",
            file=sys.stderr,
        )
    if args.json:
        print(
            json.dumps(
                strict_json(
                    {
                        "model": model.name,
                        "frame": args.frame,
                        "q": list(args.q),
                        "deflected": args.deflected,
                        "units": {"length": "m", "angle": "rad"},
                        "transform_frame_to_world": pose.tolist(),
                    }
                ),
                allow_nan=False,
            )
        )
    else:
        loaded = ", under gravity (deflected)" if args.deflected else ""
        print(f"# T_{args.frame}_to_world of {model.name} (metres{loaded})")
        for row in pose:
            print("  ".join(f"{fixed(value, 12):>15}" for value in row))
    return 0
