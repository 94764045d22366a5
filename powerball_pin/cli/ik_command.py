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
    add_model_argument,
    add_pose_arguments,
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
    ik.add_argument("--frame", default="flange", help="frame whose pose is given (default: flange)")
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
    from ..ik import describe, solve_ik

    model = model_from_args(args)
    target = pose_from_args(args)
    check_previous(args.previous, model)
    result = solve_ik(
        model, target, frame=args.frame, previous=args.previous, respect_limits=not args.all
    )
    if args.json:
        print(json.dumps(strict_json({"model": model.name, **result.to_dict()}), allow_nan=False))
        return 0 if result.found else 1
    print(f"# IK of {model.name}, frame {args.frame} ({result.method} path); angles in radians")
    print(f"# solver: {result.solver}")
    if not result.found:
        print(f"no solution: {result.reason}")
    else:
        solutions = result.solutions
        width = 9
        header = "".join(f"{'sol ' + str(i + 1):>{width}}" for i in range(len(solutions)))
        print(f"{'':10}{header}")
        for j in range(6):
            print(
                f"{'theta' + str(j + 1):10}" + "".join(f"{s.q[j]:>{width}.4f}" for s in solutions)
            )
        print(f"{'topology':10}" + "".join(f"{s.topology:>{width}}" for s in solutions))
        print(
            f"{'limits':10}"
            + "".join(f"{'ok' if s.within_limits else 'OUT':>{width}}" for s in solutions)
        )
        print(
            f"{'singular':10}"
            + "".join(f"{'yes' if s.singular else '-':>{width}}" for s in solutions)
        )
        if result.previous is not None:
            print(
                f"{'distance':10}"
                + "".join(f"{s.distance_to_previous:>{width}.4f}" for s in solutions)
            )
            nearest = result.nearest
            assert nearest is not None  # a previous configuration and at least one solution
            code = nearest.topology
            # the words of Table 4.3 belong to the Powerball kernel's codes (docs/ik.md, topology
            # codes)
            words = f" ({describe(code)})" if result.geometry is not None else ""
            print(f"nearest: solution 1, topology {code}{words}")
    for code, reason in result.dropped.items():
        print(f"dropped {code}: {reason}")
    return 0 if result.found else 1
