"""``calibrate(observations, nominal, options) -> CalibrationResult``: the whole calibration, in
named stages.

1. **prepare** (:func:`prepare`, :mod:`.preparation`, :mod:`.pose_groups`): every joint moved,
   some marker seen; the joint velocities of the residual-delay column; rows with identical joint
   angles are one pose (repeated readings), their scatter the measured repeatability; static
   data (fewer than half of the samples with a usable non-zero velocity, or a median step of
   :data:`STATIC_POSE_STEP` or more between consecutive poses) are grouped by pose and have no
   joint velocity (the arm was at rest when measured; differences across poses span the moves), a
   continuous run is grouped by time blocks;
2. **start** (:func:`start`): Circle Point Analysis aligns the camera to the base when axes 1 and
   2 each moved alone (eq. 6.11-6.12), else a Kabsch fit of nominal predictions (static poses);
   marker offsets and camera pose are refined by alternating fits with the nominal DH values
   (:mod:`.alignment`); the identifiability at the start fixes the parameters the data cannot
   determine (with the candidate families of :mod:`.term_families`; g(q) at the nominal model);
   too little data, counted in equations against identifiable parameters, is refused
   (:func:`.preparation.check_data_sufficiency`);
3. **select** (:mod:`.selection_stage`): held-out split of whole groups; "before" = nominal DH
   with the camera pose and marker offsets fitted to the training data; "geometric" = DH values
   fitted, no physical term; families set to ``auto`` are chosen by leave-one-group-out
   cross-validation and a signed-rank test over the groups (:mod:`.model_selection`,
   :mod:`.cross_validation`), refused when the groups cannot reach ``alpha``; explicit families
   are estimated without a test; "after" = the chosen model fitted to the training data;
4. **fit** (:func:`fit`): the final fit on all samples (warm start, :mod:`.robust_fit`), with
   g(q) recomputed at the estimate (outer iterations until every compliance moves by less than
   its standard deviation, at most :data:`.final_fit.GRAVITY_ITERATIONS`, :mod:`.final_fit`);
   standard deviations from the
   Jacobian and the residual variance over the inliers (robust loss, outliers beyond
   ``outlier_sigma``);
5. **validate** (:func:`.selection_stage.validate`): before, geometric and chosen model on the
   same held-out samples;
6. **write** (:func:`write`): the calibrated model (:mod:`.calibrated_model`), the warnings and
   notes, the :class:`CalibrationResult`.

Residual delay (``estimate_delay``, default on): one more parameter delta, the error of the
synchronisation delay; the joint angles are predicted as ``q0 - qdot delta`` with the samples'
joint velocities. It goes through the identifiability check last; without velocities it is fixed
with that reason.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..model.robot_model import RobotModel
from .alignment import align_frames
from .calibrated_model import (
    calibrated_model,
    delayed_angles,
    plausibility_warnings,
    wrap_angles_near,
)
from .circle_point_analysis import (
    CircleFitError,
    CPAResult,
    camera_from_axes,
    circle_point_analysis,
)
from .final_fit import Final, fit, training_fit_at_gravity
from .harmonic_terms import harmonics_in_space
from .identifiability import (
    NO_VELOCITY_REASON,
    IdentifiabilityReport,
    analyse_identifiability,
    regressor_conditioning,
)
from .measurement_model import MarkerMeasurementModel, gravity_torques_for, mass_model_for
from .model_selection import term_reasons
from .observations import MarkerObservations, SampleArrays
from .parameters import DELAY_PARAMETER_NAME, CalibrationState, ParameterSpace
from .pose_groups import (
    Repeatability,
    pose_index,
    pose_runs,
    pose_step,
    repeatability,
    time_block_groups,
)
from .preparation import (
    check_data_sufficiency,
    check_observations,
    drop_unseen_markers,
    generic_free_count,
    joint_velocities,
    training_group_count,
)
from .result import CalibrationOptions, CalibrationResult
from .selection_stage import Progress, Selected, select, validate
from .term_families import TERM_FAMILIES
from .validation import ErrorStatistics

__all__ = [
    "CalibrationOptions",
    "CalibrationResult",
    "calibrate",
    "calibrated_model",
    "check_observations",
    "joint_velocities",
]

STATIC_MOVING_FRACTION = 0.5
"""Data with fewer samples than this fraction moving (a usable non-zero joint velocity) are static
poses, grouped by pose; the others a continuous run, grouped by time blocks."""
STATIC_POSE_STEP = 0.1
"""rad: data whose median step between consecutive poses (largest joint change) is at least this
are static poses whatever their velocities say (a continuous run is sampled far finer)."""
LARGE_DELAY_RESIDUAL_S = 0.02  # beyond this the first-order q0 - qdot delta is poor: re-synchronise
DISABLED_DELAY_REASON = (
    "delay refinement switched off (estimate_delay=False, --no-delay-refinement)"
)


def calibrate(samples: SampleArrays, nominal: RobotModel, options: CalibrationOptions | None = None,
              progress: Progress | None = None) -> CalibrationResult:
    """Calibrate ``nominal`` from synchronised samples: DH values, camera pose, marker offsets and,
    where the data show them, Hayati betas and joint compliances (see the module docstring).

    BLAS runs with ``options.threads`` threads (default 1, threadpoolctl): the
    normal matrices are a few dozen columns wide, so more threads only add
    synchronisation, and on a shared machine they oversubscribe the cores
    (10,000 samples: 1.7 s with one thread, 21.7 s with OpenBLAS's default
    beside other processes). ``threads=None`` leaves the libraries' default.

    Args:
        samples: ``MarkerObservations`` or ``CalibrationSamples``: q (N, 6) rad, marker positions
            (N, K, 3) m in the tracker frame (NaN = lost), optional timestamps (ns) and joint
            velocities (rad/s).
        nominal: the model to calibrate (its DH values are the start and its inertials give g(q)).
        options: what to estimate and how (default ``CalibrationOptions()``).
        progress: called with one line of text per step and iteration, or None.

    Returns:
        The :class:`CalibrationResult`: calibrated model, parameter vector and standard deviations,
        errors before/after (all samples and held out), model selection, identifiability.

    Raises:
        CalibrationError: too little data (one line saying how many poses of how many points are
            needed), a joint that never moved, no marker seen, a model selection whose test
            cannot reach its significance on the data, or a fit that cannot be done.
    """
    options = options or CalibrationOptions()
    if options.threads is None:
        return _calibrate(samples, nominal, options, progress)
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=options.threads):
        return _calibrate(samples, nominal, options, progress)


def _calibrate(samples: SampleArrays, nominal: RobotModel, options: CalibrationOptions,
               progress: Progress | None) -> CalibrationResult:
    began = time.perf_counter()
    say = progress or (lambda _message: None)
    prepared = prepare(samples, nominal, options)
    started = start(prepared, nominal, options, say)
    selected = select(prepared.observations, prepared.group, prepared.static, started.space,
                      started.start_vector, started.torques, nominal, options, progress)
    started.identifiability.fixed_reasons.update(selected.reasons)
    prepared.notes.extend(selected.notes)
    torques = training_fit_at_gravity(selected, prepared.observations, started.torques, nominal,
                                      options, progress)
    validate(selected, prepared.observations, torques, nominal, say)
    final = fit(prepared.observations, selected, torques, nominal, options, progress)
    result = write(prepared, started, selected, final, nominal, options, say)
    result.time_s = time.perf_counter() - began
    say(f"done in {result.time_s:.2f} s: RMS {result.errors_before.rms * 1000:.3f} mm before, "
        f"{result.errors_after.rms * 1000:.3f} mm after")
    return result


@dataclass
class Prepared:
    """The samples ready to calibrate: observations, their groups and what was noticed."""

    observations: MarkerObservations
    dropped: list[str]
    warnings: list[str]
    notes: list[str]
    velocity_source: str
    samples_with_velocity: int
    static: bool
    pose: NDArray[np.intp]
    group: NDArray[np.intp]
    repeatability: Repeatability


def prepare(samples: SampleArrays, nominal: RobotModel, options: CalibrationOptions) -> Prepared:
    """Stage 1: checks, markers never seen, joint velocities, poses and groups, repeatability.

    Args:
        samples: the synchronised samples.
        nominal: the nominal model (velocity limits).
        options: ``min_joint_range``, ``estimate_delay``, ``velocity_limit_factor``,
            ``pose_tolerance``, ``selection_blocks``.

    Returns:
        :class:`Prepared`; ``group`` is the pose index of static data, the time block of a
        continuous run.

    Raises:
        CalibrationError: no marker seen, a joint that never moved.
    """
    observations = MarkerObservations.from_samples(samples)
    check_observations(observations, options.min_joint_range)
    observations, dropped = drop_unseen_markers(observations)
    warnings = [f"marker {name!r} was never seen and is left out" for name in dropped]
    notes: list[str] = []
    moving, velocity_source, velocity_note = joint_velocities(
        observations, nominal, options.velocity_limit_factor
    )
    dq = moving.dq
    samples_with_velocity = 0 if dq is None else int(np.sum(
        np.isfinite(dq).all(axis=1) & (np.abs(np.nan_to_num(dq)).max(axis=1) > 0)
    ))
    if options.estimate_delay:
        observations = moving
        notes.extend([velocity_note] if velocity_note else [])
    else:
        observations, velocity_source = observations.with_velocities(None), "none"
    # repeated readings of static poses: central differences are zero inside a pose, non-zero only
    # at its first and last reading; a continuous run moves in most samples
    static = (samples_with_velocity < STATIC_MOVING_FRACTION * observations.sample_count
              or pose_step(observations.q, options.pose_tolerance) >= STATIC_POSE_STEP)
    if static and observations.dq is not None:  # at rest when measured: differences span moves
        observations, velocity_source, samples_with_velocity = (
            observations.with_velocities(None), "none", 0)
        notes[:] = [note for note in notes if note != velocity_note]
    # a continuous run: its dwells are the only repeated poses (no search for revisited poses)
    pose = (pose_index if static else pose_runs)(observations.q, options.pose_tolerance)
    group = pose if static else time_block_groups(observations.q, options.selection_blocks,
                                                  options.pose_tolerance)
    spread = repeatability(observations, pose, options.pose_tolerance)
    if spread.sigma_m is not None:
        notes.append(
            f"{spread.readings} readings of {spread.poses} poses ({spread.repeated_poses} read "
            f"repeatedly): measured repeatability {spread.sigma_m * 1e3:.4f} mm per axis"
        )
    return Prepared(observations, dropped, warnings, notes,
                    velocity_source if options.estimate_delay else "none",
                    samples_with_velocity if options.estimate_delay else 0,
                    static, pose, group, spread)


@dataclass
class Started:
    """The start of the fit: camera pose, the parameter space with its identifiable entries."""

    cpa: CPAResult | None
    start_method: str
    start_state: CalibrationState
    space: ParameterSpace
    start_vector: NDArray[np.float64]
    torques: NDArray[np.float64] | None
    identifiability: IdentifiabilityReport
    identifiable: int = 0
    """Identifiable parameters on a generic design (the data-sufficiency count)."""


def _start_frames(observations: MarkerObservations, nominal: RobotModel,
                  options: CalibrationOptions, notes: list[str],
                  ) -> tuple[CPAResult | None, str, CalibrationState]:
    """The camera pose (CPA or Kabsch) and the marker offsets at the nominal DH values."""
    cpa: CPAResult | None = None
    camera = None
    start_method = "kabsch"
    if options.start in ("auto", "cpa"):
        try:
            cpa = circle_point_analysis(
                observations, require=(0, 1) if options.start == "cpa" else ()
            )
            camera = camera_from_axes(cpa, nominal)
            start_method = "circle_point_analysis"
        except CircleFitError as error:
            if options.start == "cpa":
                raise
            notes.append(f"Circle Point Analysis not used ({error}); camera pose from a Kabsch fit")
    camera, offsets = align_frames(nominal, observations, nominal.dh_table(), camera)
    state = CalibrationState(
        nominal.dh_table(), camera, offsets, beta=nominal.betas(), compliance=nominal.compliances(),
        harmonics=nominal.harmonics(),
    )
    return cpa, start_method, state


def start(prepared: Prepared, nominal: RobotModel, options: CalibrationOptions,
          say: Progress) -> Started:
    """Stage 2: camera pose and marker offsets, the identifiable parameters, enough data.

    Args:
        prepared: stage 1's samples and groups.
        nominal: the nominal model.
        options: ``start``, ``compliance``, ``beta``, ``fixed``, the identifiability tolerance
            and the held-out split.
        say: progress lines.

    Returns:
        :class:`Started`.

    Raises:
        CalibrationError: too little data for the identifiable parameters, or fewer than three
            poses.
    """
    observations = prepared.observations
    poses = int(prepared.pose.max()) + 1 if prepared.pose.size else 0
    if poses < 3:
        check_data_sufficiency(poses, observations.measurement_count / max(poses, 1), 0, 0,
                               observations.marker_count, options.holdout_fraction,
                               options.holdout_blocks)
    cpa, start_method, start_state = _start_frames(observations, nominal, options,
                                                   prepared.notes)
    say(f"start: camera pose from {start_method.replace('_', ' ')}")
    space = ParameterSpace(
        start_state, observations.marker_names, delay=True, beta=True, compliance=True,
        harmonics=harmonics_in_space(options.harmonics, nominal),
    )
    start_vector = space.pack(start_state)
    with_torques = options.compliance != "none" or bool(np.any(start_state.compliance))
    torques = gravity_torques_for(nominal, observations.q) if with_torques else None
    preset = term_reasons(nominal, space, np.zeros((0, 6)) if torques is None else torques,
                          options.beta, options.compliance)
    for family in TERM_FAMILIES:
        if family.reasons is not None:
            preset.update(family.reasons(space, family.setting(options)))
    if not options.estimate_delay:
        preset[DELAY_PARAMETER_NAME] = DISABLED_DELAY_REASON
    elif observations.dq is None:
        preset[DELAY_PARAMETER_NAME] = NO_VELOCITY_REASON
    measurement = MarkerMeasurementModel(nominal, observations, space, torques)
    identifiability = analyse_identifiability(
        measurement.normal_equations(start_vector, free_only=False)[0], space,
        options.identifiability_tolerance, forced_fixed=options.fixed,
        measured_points=observations.measurement_count, fixed_reasons=preset,
    )
    identifiable = _check_sufficiency(prepared, nominal, space, start_vector, preset,
                                      identifiability, options, with_torques)
    space = space.with_free(identifiability.free)
    say(f"identifiability: {int(space.free.sum())} free parameters, "
        f"{len(identifiability.fixed_reasons)} fixed")
    return Started(cpa, start_method, start_state, space, start_vector, torques, identifiability,
                   identifiable)


def _check_sufficiency(prepared: Prepared, nominal: RobotModel, space: ParameterSpace,
                       vector: NDArray[np.float64], preset: dict[str, str],
                       identifiability: IdentifiabilityReport, options: CalibrationOptions,
                       with_torques: bool) -> int:
    """Equations of the distinct training poses against the identifiable parameters (returned)."""
    observations = prepared.observations
    poses = int(prepared.pose.max()) + 1
    seen = np.zeros((poses, observations.marker_count), dtype=bool)
    rows, markers = np.nonzero(observations.valid)
    seen[prepared.pose[rows], markers] = True
    points_per_pose = float(seen.sum()) / poses
    if prepared.static:
        training = training_group_count(poses, options.holdout_fraction, options.holdout_blocks)
    else:  # a continuous run: its samples are split, not its poses
        training = round(poses * (1.0 - options.holdout_fraction))
    equations = round(3 * points_per_pose * training)
    identifiable = generic_free_count(nominal, space, vector, preset, options.fixed,
                                      options.identifiability_tolerance, with_torques)
    identifiable += int(space.delay_index is not None
                        and bool(identifiability.free[space.delay_index]))
    check_data_sufficiency(poses, points_per_pose, equations, identifiable,
                           observations.marker_count, options.holdout_fraction,
                           options.holdout_blocks)
    return identifiable


def _physics_notes(space: ParameterSpace, nominal: RobotModel, effective: bool) -> list[str]:
    """Notes on the estimated betas and on effective (lumped-mass) compliances."""
    notes = []
    beta_part = space.beta_slice
    if beta_part is not None:
        for i in np.arange(beta_part.start, beta_part.stop)[space.free[beta_part]]:
            joint = i - beta_part.start + 1
            notes.append(
                f"{space.names[i]} (Hayati, rotation about the y axis of DH frame {joint}) "
                f"estimated in place of the redundant d: axes {joint} and {joint + 1} are within "
                "1 deg of parallel"
            )
    if effective:
        notes.append(
            "no inertial data in the nominal model: the gravity torques come from the lumped-mass "
            "estimate from the DH lengths, so the compliances are effective values (right "
            "deflections, not physical stiffnesses); the calibrated model carries those "
            "estimated inertials"
        )
    return notes


def write(prepared: Prepared, started: Started, selected: Selected, final: Final,
          nominal: RobotModel, options: CalibrationOptions, say: Progress) -> CalibrationResult:
    """Stage 6: the calibrated model, warnings and notes, the :class:`CalibrationResult`.

    Args:
        prepared: stage 1.
        started: stage 2.
        selected: stages 3 and 5 (selection, held-out statistics).
        final: stage 4.
        nominal: the nominal model.
        options: the plausibility bounds.
        say: progress lines.

    Returns:
        The result (``time_s`` is the caller's to set).
    """
    space, vector = selected.space, wrap_angles_near(final.vector, started.start_vector)
    state, std = space.unpack(vector), final.std
    observations = prepared.observations
    compliance_part = space.compliance_slice
    effective = (compliance_part is not None and bool(space.free[compliance_part].any())
                 and not nominal.has_inertials)
    model = calibrated_model(nominal, state, observations.marker_names,
                             mass_model_for(nominal) if effective else None)
    notes, warnings = prepared.notes + _physics_notes(space, nominal, effective), prepared.warnings
    if final.gravity_iterations:
        notes.append(f"gravity torques recomputed at the estimate: {final.gravity_iterations} "
                     "outer iteration(s) until every compliance moved by less than its sigma")
    implausible, plausibility = plausibility_warnings(state, started.start_state, vector, std,
                                                      space, options)
    warnings.extend(plausibility)
    delay_index = space.delay_index
    if delay_index is not None and space.free[delay_index]:
        residual_delay = float(vector[delay_index])
        say(f"residual delay {residual_delay * 1e3:+.3f} ms +- {std[delay_index] * 1e3:.3f} ms")
        if abs(residual_delay) > LARGE_DELAY_RESIDUAL_S:
            warnings.append(
                f"residual delay {residual_delay * 1e3:+.1f} ms is large for the first-order model "
                "q0 - qdot delta: rebuild the samples with the corrected delay and calibrate again"
            )
    condition, o1, _ = regressor_conditioning(final.normal_all, observations.measurement_count)
    # the samples as calibrated: q0 - qdot delta, without velocities (so the result's space and
    # vector reproduce errors_after from them, and the delay is not applied twice)
    as_calibrated = MarkerObservations(delayed_angles(final.measurement, state),
                                       observations.positions, observations.marker_names,
                                       observations.timestamps_ns)
    before_all = MarkerMeasurementModel(nominal, observations, space, started.torques)
    return CalibrationResult(
        model=model, nominal=nominal, state=state, start_state=started.start_state, space=space,
        vector=vector, std=std, covariance=final.covariance, sigma=final.sigma,
        identifiability=started.identifiability, condition_number=condition,
        observability_index=o1, start_method=started.start_method, cpa=started.cpa,
        errors_before=ErrorStatistics.of(before_all.errors(selected.baseline.vector)),
        errors_after=ErrorStatistics.of(-final.residuals.reshape(-1, 3)),
        holdout_before=selected.holdout_before, holdout_after=selected.holdout_after,
        training_samples=int(selected.training.size), holdout_samples=int(selected.held_out.size),
        inliers=int(final.inliers.sum()), outliers=int((~final.inliers).sum()),
        solver=final.solver, training_solver=selected.training_fit, time_s=0.0,
        observations=as_calibrated, baseline_vector=selected.baseline.vector, warnings=warnings,
        implausible=implausible, input_observations=observations,
        dropped_markers=prepared.dropped, notes=notes,
        velocity_source=prepared.velocity_source,
        samples_with_velocity=prepared.samples_with_velocity, gravity_torques=final.torques,
        holdout_geometric=selected.holdout_geometric, model_selection=selected.selection,
        effective_compliance=effective, held_out_indices=selected.held_out,
        repeatability=prepared.repeatability, static=prepared.static,
        gravity_iterations=final.gravity_iterations,
    )

