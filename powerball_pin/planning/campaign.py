"""``plan_campaign(model, count, options) -> CampaignPlan``: N static poses to measure, and what
they will give.

1. candidates: ``options.candidates`` feasible configurations (joint limits less the margin, the
   workspace box, every marker in the tracker's view; :mod:`.candidates`), plus
   ``options.held_out`` more for the predicted held-out RMS;
2. the identification problem at the nominal model (:mod:`.design`): the calibration's parameter
   set for the terms and each candidate's scaled Jacobian rows;
3. the D-optimal choice of N of the candidates (:mod:`.optimal_design`, greedy then exchange
   passes within ``options.time_budget_s``);
4. the predicted figures (:mod:`.prediction`) of the plan and, for comparison, of N random poses
   under the same constraints, drawn two ways: as :func:`powerball_pin.motion.sequences.
   static_pose_sequence` draws them (the central 70 % of each joint range less the margin, the
   project's default random static campaign: ``random``), and uniformly over the whole range less
   the margin (N of the candidates: ``random_uniform``). The held-out poses are uniform over the
   whole range, like the candidates.

Without a tracker the camera is :data:`powerball_pin.calibration.synthetic.DEFAULT_CAMERA_POSE`
(2 m in front of the arm) and no visibility is required; the tracker pose does not change the
D criterion (rotating the rows of every pose leaves ``J^T J`` unchanged), only which poses are
visible. The poses are ordered by joint 1, then joint 2, so the run sweeps the workspace once
instead of jumping across it (the order changes no figure).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..calibration.synthetic import DEFAULT_CAMERA_POSE
from ..errors import PlanningError
from ..model.robot_model import RobotModel
from .candidates import DEFAULT_MARGIN, Tracker, checked_box, marker_layout, sample_candidates
from .design import IdentificationProblem, identification_problem, parse_terms
from .optimal_design import DEFAULT_TIME_BUDGET_S, DesignResult, d_optimal_design
from .prediction import DesignFigures, design_figures

DEFAULT_CANDIDATES = 20_000
DEFAULT_HELD_OUT = 2_000
RANDOM_RANGE_FRACTION = 0.7
"""The central share of each joint range that ``static_pose_sequence``'s random poses come from
(its default ``range_fraction``)."""
DEFAULT_NOISE_STD = 3e-5
"""Tracker noise, m per axis (0.03 mm, a laser tracker at 2 m)."""


@dataclass(frozen=True)
class PlanOptions:
    """What to plan: marker count, parameter terms, constraints (margin rad, box m, tracker),
    criterion, candidate and held-out counts, seed, tracker noise (m per axis), time budget (s) of
    the exchange passes, and the dwell (s) and speed (fraction of the limits) of the sequence."""

    markers: int = 3
    terms: tuple[str, ...] = ("geometry",)
    margin: float = DEFAULT_MARGIN
    workspace: NDArray[np.float64] | None = None
    tracker: Tracker | None = None
    criterion: str = "D"
    candidates: int = DEFAULT_CANDIDATES
    held_out: int = DEFAULT_HELD_OUT
    seed: int = 0
    noise_std: float = DEFAULT_NOISE_STD
    time_budget_s: float = DEFAULT_TIME_BUDGET_S
    dwell_s: float = 2.0
    velocity_scale: float = 0.5
    marker_offsets: NDArray[np.float64] | None = field(default=None)

    def __post_init__(self) -> None:
        object.__setattr__(self, "terms", parse_terms(self.terms))
        object.__setattr__(self, "workspace", checked_box(self.workspace))
        if not 0.0 <= self.margin < math.pi:
            raise PlanningError(f"joint-limit margin must be in [0, 180) deg, got "
                                f"{math.degrees(self.margin):g} deg")
        for name in ("candidates", "held_out"):
            if getattr(self, name) < 1:
                raise PlanningError(f"{name} must be at least 1, got {getattr(self, name)}")
        if not self.noise_std > 0:
            raise PlanningError(f"tracker noise must be positive metres, got {self.noise_std}")
        if not self.time_budget_s >= 0:
            raise PlanningError(f"time budget must be >= 0 s, got {self.time_budget_s}")
        if not self.dwell_s > 0:
            raise PlanningError(f"dwell must be a positive time (s), got {self.dwell_s}")
        if not 0.0 < self.velocity_scale <= 1.0:
            raise PlanningError(f"velocity scale must be in (0, 1], got {self.velocity_scale}")
        offsets = (marker_layout(self.markers) if self.marker_offsets is None
                   else np.asarray(self.marker_offsets, dtype=float).reshape(-1, 3))
        if offsets.shape[0] != self.markers or not np.all(np.isfinite(offsets)):
            raise PlanningError(f"marker offsets must be {self.markers} finite (x, y, z) rows (m)")
        object.__setattr__(self, "marker_offsets", offsets)

    @property
    def offsets(self) -> NDArray[np.float64]:
        """(K, 3) marker offsets in the flange, m."""
        assert self.marker_offsets is not None
        return self.marker_offsets

    @property
    def transform_world_to_camera(self) -> NDArray[np.float64]:
        """The tracker's pose (4, 4): from the tracker, else the synthetic default."""
        if self.tracker is None:
            return DEFAULT_CAMERA_POSE.copy()
        return self.tracker.transform_world_to_camera


@dataclass(frozen=True)
class CampaignPlan:
    """A plan: the model, options, chosen poses ``q`` (N, 6) rad in run order, the random poses
    of the comparison (N, 6) rad (the default static-sequence draw), the identification problem,
    the design result and the predicted figures of the plan and of both random draws."""

    model: RobotModel
    options: PlanOptions
    q: NDArray[np.float64]
    random_q: NDArray[np.float64]
    problem: IdentificationProblem
    design: DesignResult
    planned: DesignFigures
    random: DesignFigures
    random_uniform: DesignFigures
    time_s: float

    def to_dict(self) -> dict:
        """The report (``report.json``) as JSON types, SI units unless a key says mm.

        Returns:
            The plan's settings, method, parameter set, fixed parameters, the figures of the plan
            and of the random poses, and their ratios.
        """
        options = self.options
        tracker = options.tracker
        return {
            "model": self.model.name,
            "pose_count": int(self.q.shape[0]),
            "markers": options.offsets.tolist(),
            "terms": list(options.terms),
            "criterion": options.criterion,
            "method": "greedy D-optimal selection with rank-r determinant updates (Woodbury), "
                      "then Fedorov exchange passes within the time budget",
            "candidates": options.candidates,
            "held_out_poses": options.held_out,
            "seed": options.seed,
            "margin_rad": options.margin,
            "workspace_box_m": None if options.workspace is None else options.workspace.tolist(),
            "tracker": None if tracker is None else {
                "position_m": tracker.position.tolist(), "look_at_m": tracker.look_at.tolist(),
                "cone_half_angle_rad": tracker.cone_half_angle, "min_range_m": tracker.min_range},
            "transform_world_to_camera": options.transform_world_to_camera.tolist(),
            "time_budget_s": options.time_budget_s,
            "design": {"log_det_greedy": self.design.log_det_greedy,
                       "log_det": self.design.log_det, "exchange_passes": self.design.passes,
                       "swaps": self.design.swaps,
                       "stopped_by_time_budget": self.design.stopped_by_budget,
                       "design_time_s": self.design.time_s},
            "plan_time_s": self.time_s,
            "free_parameters": self.problem.free_names,
            "fixed_parameters": self.problem.identifiability.fixed_reasons,
            "planned": self.planned.to_dict(),
            "random": self.random.to_dict(),
            "random_uniform": self.random_uniform.to_dict(),
            "random_range_fraction": RANDOM_RANGE_FRACTION,
            "planned_over_random": _ratios(self.planned, self.random),
            "planned_over_random_uniform": _ratios(self.planned, self.random_uniform),
        }


def _ratios(planned: DesignFigures, random: DesignFigures) -> dict[str, float]:
    """Held-out RMS and median sigma of the plan over those of random poses."""
    return {"holdout_rms_model": planned.holdout_rms_model_m / random.holdout_rms_model_m,
            "holdout_rms_measured": planned.holdout_rms_measured_m
            / random.holdout_rms_measured_m,
            "median_sigma": float(np.median(planned.sigma / random.sigma))}


def plan_campaign(model: RobotModel, count: int, options: PlanOptions | None = None,
                  ) -> CampaignPlan:
    """Plan ``count`` static poses (see the module docstring).

    Args:
        model: the nominal robot (limits, DH table, inertials for the compliance columns).
        count: N, the number of poses.
        options: what to plan (default ``PlanOptions()``).

    Returns:
        The :class:`CampaignPlan`.

    Raises:
        PlanningError: bad options, too few feasible candidates, or N too small for the
            parameters.
    """
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):  # small dense products: one BLAS thread is fastest
        return _plan(model, count, options)


def _plan(model: RobotModel, count: int, options: PlanOptions | None) -> CampaignPlan:
    import time

    began = time.perf_counter()
    options = options or PlanOptions()
    if count < 1 or count > options.candidates:
        raise PlanningError(f"pose count must be 1..{options.candidates} (the candidates), "
                            f"got {count}")
    rng = np.random.default_rng(options.seed)
    constraints = (options.offsets, options.margin, options.workspace, options.tracker)
    q = np.concatenate([
        sample_candidates(model, options.candidates + options.held_out, rng, *constraints),
        sample_candidates(model, count, rng, *constraints, range_fraction=RANDOM_RANGE_FRACTION)])
    problem = identification_problem(model, q, options.offsets, options.transform_world_to_camera,
                                     options.terms)
    pool = problem.rows[: options.candidates]
    design = d_optimal_design(pool, count, options.criterion, options.time_budget_s)
    uniform = rng.choice(options.candidates, size=count, replace=False)
    held_out = np.arange(options.candidates, options.candidates + options.held_out)
    random = np.arange(options.candidates + options.held_out, q.shape[0])
    order = np.lexsort((q[design.indices, 1], q[design.indices, 0]))
    chosen = design.indices[order]
    planned, random_figures, uniform_figures = (
        design_figures(problem, indices, options.noise_std, held_out)
        for indices in (chosen, random, uniform))
    return CampaignPlan(model, options, q[chosen].copy(), q[random].copy(), problem, design,
                        planned, random_figures, uniform_figures, time.perf_counter() - began)
