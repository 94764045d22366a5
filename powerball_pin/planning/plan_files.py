"""The files of a plan, and reading them back for the view.

A plan directory holds

* ``sequence.json``: the static-pose sequence ``powerball arm run-sequence --sequence`` executes
  (:mod:`powerball_pin.motion.pose_sequence_file`: poses in rad, dwell s, speed fraction);
* ``poses.csv``: ``pose, q1_rad .. q6_rad, q1_deg .. q6_deg``, one row per planned pose in run
  order (pose numbers from 1), for a manual campaign;
* ``random_poses.csv``: the random poses of the comparison, same columns;
* ``report.json``: :meth:`powerball_pin.planning.campaign.CampaignPlan.to_dict` (SI units unless
  a key says mm);
* ``report.txt``: :func:`summary_lines`, what ``powerball plan`` prints.

Every file is written whole or not at all (:mod:`powerball_pin.atomic_output`).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..atomic_output import write_text_atomic
from ..errors import PlanningError
from ..model.input_limits import InputLimitError, decode_text, load_json
from ..motion.pose_sequence_file import (
    StaticPoseSequence,
    load_static_pose_sequence,
    save_static_pose_sequence,
)
from .campaign import CampaignPlan
from .candidates import Tracker

FILES = ("sequence.json", "poses.csv", "random_poses.csv", "report.json", "report.txt")


def poses_csv(q: NDArray[np.float64]) -> str:
    """CSV text of poses: a header, then ``pose, q1_rad..q6_rad, q1_deg..q6_deg`` per row.

    Args:
        q: (N, 6) rad.

    Returns:
        The text (radians with 9 decimals, degrees with 6).
    """
    header = (["pose"] + [f"q{j + 1}_rad" for j in range(6)]
              + [f"q{j + 1}_deg" for j in range(6)])
    lines = [",".join(header)]
    for n, row in enumerate(np.asarray(q, dtype=float)):
        lines.append(",".join([str(n + 1)] + [f"{v:.9f}" for v in row]
                              + [f"{v:.6f}" for v in np.degrees(row)]))
    return "\n".join(lines) + "\n"


def summary_lines(plan: CampaignPlan) -> list[str]:
    """The plan in a few lines: method, parameters, and the figures of plan and random poses.

    Args:
        plan: the plan.

    Returns:
        Lines of text (mm for lengths).
    """
    design, planned = plan.design, plan.planned
    lines = [
        f"plan for {plan.model.name}: {plan.q.shape[0]} poses of {plan.options.candidates} "
        f"candidates, {plan.options.markers} markers, terms {','.join(plan.options.terms)}, "
        f"criterion {plan.options.criterion}",
        f"  {plan.problem.parameter_count} free parameters, "
        f"{len(plan.problem.identifiability.fixed_reasons)} fixed (see report.json); greedy then "
        f"{design.passes} exchange pass(es), {design.swaps} swap(s)"
        + (" (time budget reached)" if design.stopped_by_budget else "")
        + f", {plan.time_s:.1f} s",
        f"  tracker noise {planned.noise_std_m * 1e3:.3f} mm per axis; predicted figures:",
        "                       planned   random   random (uniform)",
    ]
    columns = (planned, plan.random, plan.random_uniform)
    rows = (("condition number", [f.condition_number for f in columns], "{:9.2f}"),
            ("O1", [f.observability_index for f in columns], "{:9.4f}"),
            ("held-out RMS mm", [f.holdout_rms_model_m * 1e3 for f in columns], "{:9.4f}"),
            ("  as measured mm", [f.holdout_rms_measured_m * 1e3 for f in columns], "{:9.4f}"),
            ("median sigma ratio", [float(np.median(f.sigma / planned.sigma)) for f in columns],
             "{:9.3f}"))
    for label, values, form in rows:
        lines.append(f"  {label:<19}" + "".join(form.format(v) for v in values))
    lines.append("  (random: the central 70 % of each joint range, as static_pose_sequence draws "
                 "them; uniform: the whole range less the margin)")
    return lines


def write_plan(plan: CampaignPlan, directory: str | os.PathLike[str]) -> list[Path]:
    """Write the files of a plan into an existing directory.

    Args:
        plan: the plan.
        directory: where (the CLI passes the staging directory of its output directory).

    Returns:
        The paths written, in :data:`FILES` order.
    """
    root = Path(directory)
    options = plan.options
    return [
        save_static_pose_sequence(root / "sequence.json", StaticPoseSequence(
            plan.q, options.dwell_s, options.velocity_scale, plan.model.name)),
        write_text_atomic(root / "poses.csv", poses_csv(plan.q)),
        write_text_atomic(root / "random_poses.csv", poses_csv(plan.random_q)),
        write_text_atomic(root / "report.json", json.dumps(plan.to_dict(), indent=1) + "\n"),
        write_text_atomic(root / "report.txt", "\n".join(summary_lines(plan)) + "\n"),
    ]


@dataclass(frozen=True)
class PlanView:
    """What the view of a plan needs: poses (N, 6) rad, marker offsets (K, 3) m, the tracker (or
    None) and the workspace box (6,) m (or None)."""

    poses: NDArray[np.float64]
    marker_offsets: NDArray[np.float64]
    tracker: Tracker | None
    workspace: NDArray[np.float64] | None


def load_plan_view(directory: str | os.PathLike[str]) -> PlanView:
    """Read the poses and the setting of a plan directory.

    Args:
        directory: a directory ``powerball plan`` wrote.

    Returns:
        The :class:`PlanView`.

    Raises:
        PlanningError: a missing or malformed ``sequence.json`` or ``report.json`` (naming the
            file and key).
    """
    root = Path(directory)
    for name in ("sequence.json", "report.json"):
        if not (root / name).is_file():
            raise PlanningError(f"{root}: no {name} (not a plan directory written by "
                                "powerball plan)")
    sequence = load_static_pose_sequence(root / "sequence.json")
    path = root / "report.json"
    try:
        report = load_json(decode_text(path.read_bytes()))
        markers = np.asarray(report["markers"], dtype=float).reshape(-1, 3)
        box = report.get("workspace_box_m")
        tracker_data = report.get("tracker")
        tracker = None if tracker_data is None else Tracker(
            np.asarray(tracker_data["position_m"], dtype=float),
            np.asarray(tracker_data["look_at_m"], dtype=float),
            float(tracker_data["cone_half_angle_rad"]),
            float(tracker_data.get("min_range_m", 0.3)))
    except (InputLimitError, UnicodeDecodeError, KeyError, TypeError, ValueError) as error:
        raise PlanningError(f"{path}: malformed plan report ({error})") from None
    if not np.all(np.isfinite(markers)):
        raise PlanningError(f"{path}: key 'markers' must hold finite metres")
    workspace = None if box is None else np.asarray(box, dtype=float).reshape(6)
    return PlanView(sequence.poses, markers, tracker, workspace)
