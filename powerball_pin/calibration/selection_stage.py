"""Stages 3 and 5 of the calibration: the held-out split, the training fits and the choice of the
physical terms (**select**), and the held-out comparison (**validate**).

The held-out split takes whole groups (:mod:`.pose_groups`): every ``round(1 / fraction)``-th
pose of a static campaign (repeated readings stay together), time blocks of a continuous run.
Fits on the training samples: "before" (nominal DH, camera pose and marker offsets fitted),
"geometric" (DH values, no physical term, always fitted, so the summary can compare it with the
chosen model on the same held-out samples) and the chosen model. The families of
:data:`.term_families.TERM_FAMILIES` set to ``auto`` are candidates of the model selection
(:func:`.cross_validation.select_terms`) over the training groups; a design whose test cannot
reach ``alpha`` is refused (:func:`.model_selection.groups_needed`). Above
``options.thinned_samples`` training samples the selection, the "before" fit and the first solve
of the geometric fit run on every s-th of them (:data:`.model_selection.THINNED_SAMPLES`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..errors import CalibrationError
from ..model.robot_model import RobotModel
from .cross_validation import CrossValidation, select_terms
from .measurement_model import MarkerMeasurementModel
from .model_selection import (
    SELECTION_TEST,
    ModelSelection,
    groups_needed,
    selection_subset,
    smallest_reachable_p,
)
from .observations import MarkerObservations
from .parameters import ParameterSpace
from .result import CalibrationOptions
from .robust_fit import frames_only, robust_fit
from .solvers import SolverResult
from .term_families import TERM_FAMILIES
from .validation import ErrorStatistics, time_block_split

Progress = Callable[[str], None]
NO_ERRORS = ErrorStatistics(float("nan"), float("nan"), float("nan"), 0)
"""The statistics of no held-out sample (held-out fraction 0)."""


@dataclass
class Selected:
    """The split, the training fits, the chosen space and (after :func:`validate`) the held-out
    statistics."""

    training: NDArray[np.intp]
    held_out: NDArray[np.intp]
    space: ParameterSpace
    baseline: SolverResult
    geometric_fit: SolverResult
    training_fit: SolverResult
    scale: float | None
    selection: ModelSelection
    reasons: dict[str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    holdout_before: ErrorStatistics = field(default_factory=lambda: NO_ERRORS)
    holdout_after: ErrorStatistics = field(default_factory=lambda: NO_ERRORS)
    holdout_geometric: ErrorStatistics | None = None


def group_split(group: NDArray[np.intp], static: bool, options: CalibrationOptions,
                ) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Held-out split of whole groups: every ``round(1 / fraction)``-th pose (static data), or the
    time blocks of :func:`.validation.time_block_split` moved to group boundaries.

    Args:
        group: (N,) group index of every sample (poses, or time blocks in time order).
        static: the groups are poses.
        options: ``holdout_fraction`` and ``holdout_blocks``.

    Returns:
        (training sample indices, held-out sample indices), sorted.
    """
    n = group.size
    if static:
        count = int(group.max()) + 1 if n else 0
        train_groups, _ = time_block_split(count, options.holdout_fraction,
                                           min(options.holdout_blocks, max(count, 1)),
                                           min_block=1)
        training = np.isin(group, train_groups)
    else:
        train_rows, _ = time_block_split(n, options.holdout_fraction, options.holdout_blocks)
        training = np.zeros(n, dtype=bool)
        training[train_rows] = True
        # a dwell (one pose run) goes where its first sample goes
        first = np.r_[0, np.flatnonzero(np.diff(group) != 0) + 1]
        training = np.repeat(training[first], np.diff(np.r_[first, n]))
    return np.flatnonzero(training), np.flatnonzero(~training)


def _families(space: ParameterSpace, options: CalibrationOptions,
              ) -> tuple[dict[str, NDArray[np.intp]], list[str], NDArray[np.bool_],
                         NDArray[np.bool_]]:
    """(auto families -> free indices, explicit families, free mask without auto families,
    geometric free mask)."""
    auto: dict[str, NDArray[np.intp]] = {}
    explicit: list[str] = []
    base_free, geometric_free = space.free.copy(), space.free.copy()
    for family in TERM_FAMILIES:
        part = family.part(space)
        if part is None:
            continue
        geometric_free[part] = False
        for name, indices in family.groups(space, options).items():
            auto[name] = indices
            base_free[indices] = False
        if family.explicit(options) and space.free[part].any():
            explicit.append(family.name)
    return auto, explicit, base_free, geometric_free


def _refuse_weak_test(groups: int, static: bool, options: CalibrationOptions,
                      auto: dict[str, NDArray[np.intp]]) -> None:
    """One line when the test over ``groups`` groups cannot reach ``alpha``."""
    alpha = options.selection_alpha
    if smallest_reachable_p(groups) < alpha:
        return
    needed = groups_needed(alpha)
    kind = "training poses" if static else "time blocks (selection_blocks)"
    names = ", ".join(auto)
    raise CalibrationError(
        f"model selection of {names} refused: a one-sided signed-rank test over {groups} "
        f"{kind} cannot reach p below {smallest_reachable_p(groups):.3g} (alpha {alpha:g}); "
        f"measure at least {needed} {kind}, or choose the terms explicitly "
        "(--compliance none|all|2,3, --beta none|on)"
    )


def select(observations: MarkerObservations, group: NDArray[np.intp], static: bool,
           space: ParameterSpace, start_vector: NDArray[np.float64],
           torques: NDArray[np.float64] | None, nominal: RobotModel, options: CalibrationOptions,
           progress: Progress | None) -> Selected:
    """Stage 3: the held-out split, the training fits and the choice of the physical terms.

    Args:
        observations: all samples.
        group: (N,) group of every sample (poses or time blocks).
        static: the groups are poses.
        space: the parameter space with its identifiable entries free.
        start_vector: the start (nominal DH values, aligned camera and markers).
        torques: g(q) (N, 6) N m at the nominal model, or None.
        nominal: the nominal model.
        options: the split, the families' settings, ``selection_alpha``, the loss.
        progress: progress lines, or None.

    Returns:
        :class:`Selected` (held-out statistics still empty: :func:`validate`).

    Raises:
        CalibrationError: no marker seen in the training samples, a test that cannot reach
            ``alpha`` on the training groups, a fit that cannot be done.
    """
    say = progress or (lambda _message: None)
    training, held_out = group_split(group, static, options)
    train_obs = observations.subset(training)
    if train_obs.measurement_count == 0:
        raise CalibrationError("no marker is seen in the training samples")
    train_torques = None if torques is None else torques[training]
    train_group = np.unique(group[training], return_inverse=True)[1]
    thin_index = selection_subset(train_obs.sample_count, options.thinned_samples)
    thinned = thin_index.size < train_obs.sample_count
    thin_obs = train_obs.subset(thin_index) if thinned else train_obs
    thin_torques = None if train_torques is None else train_torques[thin_index]

    def model(obs: MarkerObservations, space_of: ParameterSpace,
              rows_torques: NDArray[np.float64] | None) -> MarkerMeasurementModel:
        return MarkerMeasurementModel(nominal, obs, space_of, rows_torques)

    baseline, _ = robust_fit(
        model(thin_obs, frames_only(space), thin_torques), start_vector, options, progress,
        "nominal DH, aligning camera and markers"
        + (f" ({thin_obs.sample_count} of the training samples)" if thinned else ""), stages=1,
    )
    auto, explicit, base_free, geometric_free = _families(space, options)
    if auto:
        _refuse_weak_test(int(np.unique(train_group[thin_index]).size), static, options, auto)
    geometric, scale = robust_fit(
        model(train_obs, space.with_free(geometric_free), train_torques), baseline.vector,
        options, progress, "training fit, geometric model",
        coarse=model(thin_obs, space.with_free(geometric_free), thin_torques) if thinned else None,
    )
    fits: dict[bytes, SolverResult] = {geometric_free.tobytes(): geometric}

    def training_fit_of(free: NDArray[np.bool_]) -> SolverResult:
        key = free.tobytes()
        if key not in fits:
            kinds = sorted({space.kind(int(i)) for i in np.flatnonzero(free & ~geometric_free)})
            fits[key] = robust_fit(model(train_obs, space.with_free(free), train_torques),
                                   geometric.vector, options, progress,
                                   "training fit, " + ", ".join(kinds), scale=scale)[0]
        return fits[key]

    chosen_free = base_free
    reasons: dict[str, str] = {}
    notes: list[str] = []
    selection = ModelSelection("explicit", list(explicit), alpha=options.selection_alpha,
                               explicit=list(explicit))
    if auto:
        chosen_free, selection, reasons, notes = _choose(
            thin_obs, train_group[thin_index], static, space, thin_torques, nominal, options,
            scale, base_free, auto, training_fit_of if not thinned else None, geometric, say,
        )
        selection.explicit = list(explicit)
        selection.training_samples = train_obs.sample_count
    chosen = space.with_free(chosen_free)
    selection.estimated = [chosen.names[i] for i in np.flatnonzero(chosen_free & ~geometric_free)]
    return Selected(training, held_out, chosen, baseline, geometric, training_fit_of(chosen_free),
                    scale, selection, reasons, notes)


def _choose(cv_obs: MarkerObservations, cv_group: NDArray[np.intp], static: bool,
            space: ParameterSpace, cv_torques: NDArray[np.float64] | None, nominal: RobotModel,
            options: CalibrationOptions, scale: float | None, base_free: NDArray[np.bool_],
            auto: dict[str, NDArray[np.intp]],
            training_fit_of: Callable[[NDArray[np.bool_]], SolverResult] | None,
            geometric: SolverResult, say: Progress,
            ) -> tuple[NDArray[np.bool_], ModelSelection, dict[str, str], list[str]]:
    """The cross-validated forward selection of the ``auto`` families on the CV samples."""
    cv_fits: dict[bytes, SolverResult] = {}

    def cv_start(free: NDArray[np.bool_]) -> NDArray[np.float64]:
        """The candidate's fit on the cross-validation samples, the point of the one-step folds."""
        if training_fit_of is not None:
            return training_fit_of(free).vector
        key = free.tobytes()
        if key not in cv_fits:
            cv_fits[key] = robust_fit(
                MarkerMeasurementModel(nominal, cv_obs, space.with_free(free), cv_torques),
                geometric.vector, options, None, "selection fit", scale=scale,
            )[0]
        return cv_fits[key].vector

    cv_group = np.unique(cv_group, return_inverse=True)[1]
    cross_validation = CrossValidation(nominal, space, cv_obs, cv_torques, cv_group,
                                       options.selection_folds, options.loss, scale, cv_start)
    kind = "poses" if static else "time blocks"
    say(f"model selection of {', '.join(auto)}: cross-validation over "
        f"{cross_validation.group_count} training {kind} ({cross_validation.fold_count} folds; "
        f"{SELECTION_TEST}, alpha {options.selection_alpha:g})")
    chosen_free, selection, reasons, note = select_terms(
        cross_validation, base_free, auto, options.selection_alpha, space.names
    )
    selection.group_kind = kind
    for candidate in selection.candidates:
        say(f"  {candidate.name}: held-out RMS {candidate.rms_m * 1e3:.4f} mm"
            + ("" if candidate.p_value is None else f", p = {candidate.p_value:.3g}"
               + (" (kept)" if candidate.kept else " (not kept)")))
    return chosen_free, selection, reasons, [note] if note else []


def validate(selected: Selected, observations: MarkerObservations,
             torques: NDArray[np.float64] | None, nominal: RobotModel, say: Progress) -> None:
    """Stage 5: before, geometric and chosen model on the same held-out samples (in place).

    Args:
        selected: stage 3's fits and split (its statistics are set).
        observations: all samples.
        torques: g(q) (N, 6) N m at the nominal model, or None.
        nominal: the nominal model.
        say: progress lines.
    """
    held_out = selected.held_out
    if not held_out.size:
        return
    test = MarkerMeasurementModel(nominal, observations.subset(held_out), selected.space,
                                  None if torques is None else torques[held_out])
    selected.holdout_before = ErrorStatistics.of(test.errors(selected.baseline.vector))
    selected.holdout_after = ErrorStatistics.of(test.errors(selected.training_fit.vector))
    selected.holdout_geometric = ErrorStatistics.of(test.errors(selected.geometric_fit.vector))
    say(f"held-out RMS: {selected.holdout_before.rms * 1000:.3f} mm before, "
        f"{selected.holdout_geometric.rms * 1000:.3f} mm geometric, "
        f"{selected.holdout_after.rms * 1000:.3f} mm after")
