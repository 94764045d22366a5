"""``powerball plan``: choose the static poses of a measurement campaign and predict its accuracy.

A thin layer over :func:`powerball_pin.planning.campaign.plan_campaign` and
:func:`powerball_pin.planning.plan_files.write_plan`. Units at this edge: the margin and the view
cone in degrees, the tracker noise in millimetres, positions and the box in metres; everything is
converted to SI before the API is called.
"""

from __future__ import annotations

import argparse
import math

from . import CliError
from .arguments import add_force_argument, add_model_argument, finite_float, model_from_args


def _numbers(count: int, what: str):
    def parse(text: str) -> tuple[float, ...]:
        try:
            values = tuple(float(part) for part in text.split(","))
        except ValueError:
            raise argparse.ArgumentTypeError(f"{what}: expected {count} comma-separated numbers "
                                             f"(m), got {text!r}") from None
        if len(values) != count or not all(math.isfinite(v) for v in values):
            raise argparse.ArgumentTypeError(f"{what}: expected {count} finite comma-separated "
                                             f"numbers (m), got {text!r}")
        return values

    return parse


def register(subparsers: argparse._SubParsersAction) -> None:
    plan = subparsers.add_parser(
        "plan", help="choose N static calibration poses (D-optimal) and predict their accuracy")
    add_model_argument(plan)
    plan.add_argument("--count", type=int, required=True, metavar="N", help="number of poses")
    plan.add_argument("--markers", type=int, default=3, metavar="K",
                      help="markers on the flange, 1..12 (default: 3)")
    plan.add_argument("--terms", default="geometry", metavar="LIST",
                      help="parameter groups: geometry (always), beta, compliance, comma-separated "
                           "(default: geometry)")
    plan.add_argument("--workspace", type=_numbers(6, "--workspace"), metavar="BOX",
                      help="box every marker and the flange stay in, world frame: "
                           "x_min,y_min,z_min,x_max,y_max,z_max (m); write --workspace=-0.6,... "
                           "when it starts with a minus sign")
    plan.add_argument("--tracker-at", type=_numbers(3, "--tracker-at"), metavar="XYZ",
                      help="tracker position x,y,z (m, world); with --view-cone every marker must "
                           "be in its view")
    plan.add_argument("--look-at", type=_numbers(3, "--look-at"), metavar="XYZ",
                      help="point the tracker looks at (m, world; default: the box centre, else "
                           "the shoulder, base origin + d_1)")
    plan.add_argument("--view-cone", type=finite_float, metavar="DEG",
                      help="half-angle of the tracker's view cone, degrees")
    plan.add_argument("--margin", type=finite_float, default=5.0, metavar="DEG",
                      help="distance kept from the joint limits, degrees (default: 5)")
    plan.add_argument("--criterion", choices=("D", "O1"), default="D",
                      help="D-optimality (default) or O1 (the same choice at a fixed N)")
    plan.add_argument("--candidates", type=int, default=20_000, metavar="C",
                      help="random feasible candidate poses (default: 20000)")
    plan.add_argument("--noise", type=finite_float, default=0.03, metavar="MM",
                      help="tracker noise per axis for the predicted figures, mm (default: 0.03)")
    plan.add_argument("--time-budget", type=finite_float, default=5.0, metavar="S",
                      help="seconds for the exchange passes after the greedy choice (default: 5)")
    plan.add_argument("--dwell", type=finite_float, default=2.0, metavar="S",
                      help="rest at each pose in the sequence, s (default: 2)")
    plan.add_argument("--velocity-scale", type=finite_float, default=0.5,
                      help="speed of the moves, fraction of the velocity limits (default: 0.5)")
    plan.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    plan.add_argument("-o", "--output", required=True, metavar="DIR",
                      help="directory for sequence.json, poses.csv, random_poses.csv, "
                           "report.json, report.txt")
    add_force_argument(plan)
    plan.set_defaults(func=run_plan)


def _tracker(args: argparse.Namespace, model):
    import numpy as np

    from ..planning.candidates import Tracker

    if args.tracker_at is None and args.view_cone is None:
        return None
    if args.tracker_at is None or args.view_cone is None:
        raise CliError("--tracker-at and --view-cone go together")
    if args.look_at is not None:
        look_at = np.array(args.look_at)
    elif args.workspace is not None:
        box = np.array(args.workspace)
        look_at = 0.5 * (box[:3] + box[3:])
    else:
        look_at = (model.transform_base_to_world @ [0.0, 0.0, model.dh_table()[0, 1], 1.0])[:3]
    return Tracker(np.array(args.tracker_at), look_at, math.radians(args.view_cone))


def run_plan(args: argparse.Namespace) -> int:
    from ..atomic_output import check_output_directory, output_directory
    from ..planning.campaign import PlanOptions, plan_campaign
    from ..planning.plan_files import summary_lines, write_plan

    inputs = [args.model]
    check_output_directory(args.output, args.force, inputs)  # before the planning, not after
    model = model_from_args(args)
    options = PlanOptions(markers=args.markers, terms=tuple(args.terms.split(",")),
                          margin=math.radians(args.margin), workspace=args.workspace,
                          tracker=_tracker(args, model), criterion=args.criterion,
                          candidates=args.candidates, seed=args.seed, noise_std=args.noise * 1e-3,
                          time_budget_s=args.time_budget, dwell_s=args.dwell,
                          velocity_scale=args.velocity_scale)
    plan = plan_campaign(model, args.count, options)
    with output_directory(args.output, args.force, inputs) as staging:
        write_plan(plan, staging)
    for line in summary_lines(plan):
        print(line)
    print(f"wrote {args.output}/: sequence.json (powerball arm run-sequence --sequence), "
          "poses.csv, random_poses.csv, report.json, report.txt")
    return 0
