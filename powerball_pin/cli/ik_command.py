"""``powerball ik``: inverse kinematics of one pose (thin layer over
:func:`powerball_pin.ik.solve_ik`).

Prints a table like thesis Table 4.3 (one column per solution: theta1..theta6
in radians, the topology code, limits and singular flags), or JSON with
``--json``. The pose is the frame's pose in the world, in metres.
"""

from __future__ import annotations

import argparse
import json

from .arguments import (
    DH_FLANGE,
    add_model_argument,
    add_pose_arguments,
    check_frame,
    check_previous,
    finite_float,
    model_from_args,
    pose_from_args,
    strict_json,
)


def register(subparsers: argparse._SubParsersAction) -> None:
    ik = subparsers.add_parser(
        "ik", help="inverse kinematics: all solutions for a pose (metres in, radians out)",
        description="All IK solutions of a frame pose in the world, with topology codes (wrist, "
                    "elbow, "
        "shoulder bits; thesis Table 4.3 for the Powerball; g01.. for a general 6R arm). The "
        "solver "
        "follows the model's geometry class (OPW family, UR family, general 6R) and is named.",
    )
    add_pose_arguments(ik)
    add_model_argument(ik)
    ik.add_argument(
        "--frame", default=DH_FLANGE,
        help="frame whose pose is given, rigid to the flange: dh_flange (DH frame 6), tool0, "
             "link_6 or a fixed frame of the model file (default: dh_flange; 'flange' is refused: "
             "it follows REP 199 now, see docs/model.md)",
    )
    ik.add_argument(
        "--previous",
        nargs=6,
        type=finite_float,
        metavar="Q",
        help="previous joint angles q1..q6 in radians: sort by distance, pick the nearest",
    )
    ik.add_argument("--all", action="store_true", help="include solutions outside the joint limits")
    ik.add_argument("--json", action="store_true", help="print JSON")
    ik.set_defaults(func=run_ik)


def run_ik(args: argparse.Namespace) -> int:
    from ..compiled import interpret_kernels
    from ..ik import solve_ik
    from ..ik.kernel_choice import forced_choice

    # one pose in a process of its own: interpreted, unless POWERBALL_PIN_COMPILE=1 asks for
    # Numba (in a longer-lived process the kernel policy decides: a switch would outlive the call)
    if args.whole_process and not forced_choice():
        interpret_kernels()

    model = model_from_args(args)
    target = pose_from_args(args)
    check_previous(args.previous, model)
    result = solve_ik(
        model, target, frame=check_frame(args.frame), previous=args.previous,
        respect_limits=not args.all,
    )
    if args.json:
        print(json.dumps(strict_json({"model": model.name, **result.to_dict()}), allow_nan=False))
        return 0 if result.found else 1
    print("\n".join(ik_report_lines(model.name, args.frame, result)))
    return 0 if result.found else 1


def ik_report_lines(model_name: str, frame: str, result) -> list[str]:
    """The printed report of one ``IKResult``: header, solution table (4 decimals, never
    ``-0.0000``), nearest, and each distinct drop reason once with the codes it applies to (none
    repeating the ``no solution`` line)."""
    from ..ik import describe
    from ..number_format import fixed

    lines = [f"# IK of {model_name}, frame {frame} ({result.method} path); angles in radians",
             f"# solver: {result.solver}"]
    if not result.found:
        lines.append(f"no solution: {result.reason}")
    else:
        solutions = result.solutions
        width = 9

        def row(label: str, cells: list[str]) -> str:
            return f"{label:10}" + "".join(f"{cell:>{width}}" for cell in cells)

        lines.append(row("", [f"sol {i + 1}" for i in range(len(solutions))]))
        for j in range(len(solutions[0].q)):
            lines.append(row(f"theta{j + 1}", [fixed(s.q[j]) for s in solutions]))
        lines.append(row("topology", [s.topology for s in solutions]))
        lines.append(row("limits", ["ok" if s.within_limits else "OUT" for s in solutions]))
        lines.append(row("singular", ["yes" if s.singular else "-" for s in solutions]))
        if result.previous is not None:
            lines.append(row("distance", [fixed(s.distance_to_previous) for s in solutions]))
            nearest = result.nearest
            assert nearest is not None  # a previous configuration and at least one solution
            code = nearest.topology
            # the words of Table 4.3 belong to the Powerball kernel's codes (docs/ik.md, topology
            # codes)
            words = f" ({describe(code)})" if result.geometry is not None else ""
            lines.append(f"nearest: solution 1, topology {code}{words}")
    codes_by_reason: dict[str, list[str]] = {}
    for code, reason in result.dropped.items():
        codes_by_reason.setdefault(reason, []).append(code)
    for reason, codes in codes_by_reason.items():
        if result.found or reason != result.reason:
            lines.append(f"dropped {', '.join(codes)}: {reason}")
    return lines
