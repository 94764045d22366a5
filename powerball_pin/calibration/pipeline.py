"""``calibrate(observations, nominal, options) -> CalibrationResult``: the whole calibration.

1. checks (:mod:`.preparation`): enough samples, every joint moved, some marker seen; the joint
   velocities of the residual-delay column;
2. start: Circle Point Analysis aligns the camera to the base when axes 1 and 2
   each moved alone (eq. 6.11-6.12), else a Kabsch fit of nominal predictions
   (static poses); marker offsets and camera pose are then refined by
   alternating fits with the nominal DH values (:mod:`.alignment`);
3. identifiability at the start fixes the parameters the data cannot determine
   (with the candidate Hayati betas and joint compliances of
   :mod:`.model_selection`; g(q) is computed once, at the nominal model);
4. held-out split by time blocks; "before" = nominal DH with the camera pose
   and marker offsets fitted to the training data; "geometric" = DH values
   fitted, no beta, no compliance; with ``auto`` terms, k-fold forward
   selection on the training samples (:mod:`.cross_validation`) decides which
   of beta and compliance stay; "after" = the chosen model fitted to the
   training data; all scored on the held-out samples. Above
   ``options.thinned_samples`` training samples the selection, the "before"
   fit and the first solve of the geometric fit run on every s-th of them
   (:data:`.model_selection.THINNED_SAMPLES`); the other fits use all;
5. the final fit on all samples (warm start, :mod:`.robust_fit`) gives the
   calibrated model (:mod:`.calibrated_model`), standard deviations from the
   Jacobian and the residual variance, and the inlier/outlier count (robust
   loss, outliers beyond ``outlier_sigma``).

Residual delay (``estimate_delay``, default on): one more parameter delta, the
error of the synchronisation delay; the joint angles are predicted as
``q0 - qdot delta`` with the samples' joint velocities. It goes through the
identifiability check last; without velocities it is fixed with that reason.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from ..errors import CalibrationError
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
from .cross_validation import CrossValidation, select_terms
from .harmonic_terms import harmonic_groups, harmonic_reasons, harmonics_in_space
from .identifiability import (
    NO_VELOCITY_REASON,
    analyse_identifiability,
    regressor_conditioning,
)
from .measurement_model import MarkerMeasurementModel, gravity_torques_for, mass_model_for
from .model_selection import SELECTION_TEST, ModelSelection, selection_subset, term_reasons
from .observations import MarkerObservations, SampleArrays
from .parameters import DELAY_PARAMETER_NAME, CalibrationState, ParameterSpace
from .preparation import check_observations, drop_unseen_markers, joint_velocities
from .result import CalibrationOptions, CalibrationResult
from .robust_fit import frames_only, robust_fit
from .solvers import SolverResult
from .validation import ErrorStatistics, covariance_from_normal, robust_sigma, time_block_split

__all__ = [
    "CalibrationOptions",
    "CalibrationResult",
    "calibrate",
    "calibrated_model",
    "check_observations",
    "joint_velocities",
]

LARGE_DELAY_RESIDUAL_S = 0.02  # beyond this the first-order q0 - qdot delta is poor: re-synchronise
DISABLED_DELAY_REASON = (
    "delay refinement switched off (estimate_delay=False, --no-delay-refinement)"
)
Progress = Callable[[str], None]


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
        CalibrationError: too few samples, a joint that never moved, no marker seen, or a fit that
            cannot be done (e.g. fewer marker positions than free parameters).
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
    observations = MarkerObservations.from_samples(samples)
    check_observations(observations, options.min_joint_range)
    observations, dropped = drop_unseen_markers(observations)
    warnings = [f"marker {name!r} was never seen and is left out" for name in dropped]
    notes: list[str] = []
    velocity_source = "none"
    if options.estimate_delay:
        observations, velocity_source, velocity_note = joint_velocities(
            observations, nominal, options.velocity_limit_factor
        )
        if velocity_note:
            notes.append(velocity_note)
    else:
        observations = observations.with_velocities(None)
    samples_with_velocity = (
        0
        if observations.dq is None
        else int(
            np.sum(
                np.isfinite(observations.dq).all(axis=1)
                & (np.abs(np.nan_to_num(observations.dq)).max(axis=1) > 0)
            )
        )
    )
    dh_nominal = nominal.dh_table()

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
    say(f"start: camera pose from {start_method.replace('_', ' ')}")
    camera, offsets = align_frames(nominal, observations, dh_nominal, camera)
    start_state = CalibrationState(
        dh_nominal, camera, offsets, beta=nominal.betas(), compliance=nominal.compliances(),
        harmonics=nominal.harmonics(),
    )
    space = ParameterSpace(
        start_state, observations.marker_names, delay=True, beta=True, compliance=True,
        harmonics=harmonics_in_space(options.harmonics, nominal),
    )
    beta_part, compliance_part = space.beta_slice, space.compliance_slice
    assert beta_part is not None and compliance_part is not None
    start_vector = space.pack(start_state)
    mass_model = mass_model_for(nominal)
    # g(q) once, at the starting model (not needed when the compliances are neither estimated nor
    # given)
    with_torques = options.compliance != "none" or bool(np.any(start_state.compliance))
    torques = gravity_torques_for(nominal, observations.q) if with_torques else None

    def rows(indices: NDArray[np.intp]) -> NDArray[np.float64] | None:
        return None if torques is None else torques[indices]

    measurement_all = MarkerMeasurementModel(nominal, observations, space, torques)
    preset = term_reasons(
        nominal,
        space,
        np.zeros((0, 6)) if torques is None else torques,
        options.beta,
        options.compliance,
    )
    preset.update(harmonic_reasons(space, options.harmonics))
    if not options.estimate_delay:
        preset[DELAY_PARAMETER_NAME] = DISABLED_DELAY_REASON
    elif observations.dq is None:
        preset[DELAY_PARAMETER_NAME] = NO_VELOCITY_REASON
    identifiability = analyse_identifiability(
        measurement_all.normal_equations(start_vector, free_only=False)[0],
        space,
        options.identifiability_tolerance,
        forced_fixed=options.fixed,
        measured_points=observations.measurement_count,
        fixed_reasons=preset,
    )
    space = space.with_free(identifiability.free)
    say(
        f"identifiability: {int(space.free.sum())} free parameters, "
        f"{len(identifiability.fixed_reasons)} fixed"
    )
    if observations.measurement_count * 3 < 2 * space.free.sum():
        raise CalibrationError(
            f"too few samples: {observations.measurement_count} marker positions for "
            f"{int(space.free.sum())} free parameters"
        )

    training, held_out = time_block_split(observations.sample_count, options.holdout_fraction,
                                          options.holdout_blocks)
    train_obs = observations.subset(training)
    if train_obs.measurement_count == 0:
        raise CalibrationError("no marker is seen in the training samples")
    train_torques = rows(training)
    # at most thinned_samples of them (every s-th) for the model selection's cross-validation,
    # the nominal fit ("before") and the first solve of the geometric fit; the rest uses all
    thin_index = selection_subset(train_obs.sample_count, options.thinned_samples)
    thinned = thin_index.size < train_obs.sample_count
    thin_obs = train_obs.subset(thin_index) if thinned else train_obs
    thin_torques = (
        train_torques if train_torques is None or not thinned else train_torques[thin_index]
    )
    baseline, _ = robust_fit(
        MarkerMeasurementModel(nominal, thin_obs, frames_only(space), thin_torques),
        start_vector,
        options,
        progress,
        "nominal DH, aligning camera and markers"
        + (f" ({thin_obs.sample_count} of the training samples)" if thinned else ""),
        stages=1,
    )
    groups = {}
    base_free = space.free.copy()
    for kind, part in (("beta", beta_part), ("compliance", compliance_part)):
        indices = np.arange(part.start, part.stop)[space.free[part]]
        if getattr(options, kind) == "auto" and indices.size:
            groups[kind] = indices
            base_free[indices] = False
    harmonics = harmonic_groups(space, space.free, options.harmonics)
    for indices in harmonics.values():
        base_free[indices] = False
    groups.update(harmonics)
    geometric_free = base_free.copy()
    geometric_free[beta_part] = False
    geometric_free[compliance_part] = False
    if space.harmonic_slice is not None:
        geometric_free[space.harmonic_slice] = False
    # explicit terms: one fit of the model asked for; auto (or no terms): the geometric fit comes
    # first
    first_free = (
        geometric_free if groups or np.array_equal(base_free, geometric_free) else base_free
    )
    first_fit, scale = robust_fit(
        MarkerMeasurementModel(nominal, train_obs, space.with_free(first_free), train_torques),
        baseline.vector,
        options,
        progress,
        "training fit" + (", geometric model" if first_free is geometric_free else ""),
        coarse=(
            MarkerMeasurementModel(nominal, thin_obs, space.with_free(first_free), thin_torques)
            if thinned
            else None
        ),
    )
    fits: dict[bytes, SolverResult] = {first_free.tobytes(): first_fit}
    geometric_fit = first_fit if first_free is geometric_free else None

    def training_fit_of(free: NDArray[np.bool_]) -> SolverResult:
        key = free.tobytes()
        if key not in fits:
            label = "training fit, " + ", ".join(
                sorted({space.kind(int(i)) for i in np.flatnonzero(free & ~geometric_free)})
            )
            fits[key] = robust_fit(
                MarkerMeasurementModel(nominal, train_obs, space.with_free(free), train_torques),
                first_fit.vector,
                options,
                progress,
                label,
                scale=scale,
            )[0]
        return fits[key]

    selection = ModelSelection("explicit" if not groups else "auto", [])
    chosen_free = base_free
    if groups:
        cv_obs, cv_torques = thin_obs, thin_torques
        cv_fits: dict[bytes, SolverResult] = {}

        def cv_start(free: NDArray[np.bool_]) -> NDArray[np.float64]:
            """Start of the folds: the model's fit on the cross-validation samples."""
            if not thinned:
                return training_fit_of(free).vector
            key = free.tobytes()
            if key not in cv_fits:
                cv_fits[key] = robust_fit(
                    MarkerMeasurementModel(nominal, cv_obs, space.with_free(free), cv_torques),
                    first_fit.vector,
                    options,
                    None,
                    "selection fit",
                    scale=scale,
                )[0]
            return cv_fits[key].vector

        cross_validation = CrossValidation(nominal, space, cv_obs, cv_torques, options, scale,
                                           cv_start)
        say(f"model selection: {options.selection_folds}-fold cross-validation of "
            f"{', '.join(groups)} on {cv_obs.sample_count} of {train_obs.sample_count} training "
            f"samples ({SELECTION_TEST}, alpha {options.selection_alpha:g})")
        chosen_free, selection, reasons, note = select_terms(
            cross_validation, base_free, groups, options, space.names
        )
        selection.training_samples = train_obs.sample_count
        notes.extend([note] if note else [])
        identifiability.fixed_reasons.update(reasons)
        for candidate in selection.candidates:
            say(f"  {candidate.name}: cross-validated RMS {candidate.rms_m * 1e3:.4f} mm"
                + ("" if candidate.p_value is None else f", p = {candidate.p_value:.3g}"
                   + (" (kept)" if candidate.kept else " (not kept)")))
    space = space.with_free(chosen_free)
    for i in np.arange(beta_part.start, beta_part.stop)[space.free[beta_part]]:
        joint = i - beta_part.start + 1
        notes.append(
            f"{space.names[i]} (Hayati, rotation about the y axis of DH frame {joint}) estimated "
            "in place of "
            f"the redundant d: axes {joint} and {joint + 1} are within 1 deg of parallel"
        )
    training_fit = training_fit_of(chosen_free)
    measurement_all = MarkerMeasurementModel(nominal, observations, space, torques)

    holdout_geometric = None
    if held_out.size:
        test_model = MarkerMeasurementModel(
            nominal, observations.subset(held_out), space, rows(held_out)
        )
        holdout_before = ErrorStatistics.of(test_model.errors(baseline.vector))
        holdout_after = ErrorStatistics.of(test_model.errors(training_fit.vector))
        if geometric_fit is not None:
            holdout_geometric = ErrorStatistics.of(test_model.errors(geometric_fit.vector))
        say(
            f"held-out RMS: {holdout_before.rms * 1000:.3f} mm before, "
            + (
                ""
                if holdout_geometric is None
                else f"{holdout_geometric.rms * 1000:.3f} mm geometric, "
            )
            + f"{holdout_after.rms * 1000:.3f} mm after"
        )
    else:
        holdout_before = holdout_after = ErrorStatistics.of(np.zeros((0, 3)))

    final, _ = robust_fit(
        measurement_all, training_fit.vector, options, progress, "final fit", scale=scale
    )
    vector = wrap_angles_near(final.vector, start_vector)
    state = space.unpack(vector)
    residuals = measurement_all.residuals(vector)
    sigma_robust = robust_sigma(residuals)
    norms = np.linalg.norm(residuals.reshape(-1, 3), axis=1)
    inlier_points = norms <= options.outlier_sigma * max(sigma_robust, 1e-12) * math.sqrt(3)
    inlier_rows = np.repeat(inlier_points, 3)
    normal_inliers, _ = measurement_all.normal_equations(vector, weights=inlier_rows.astype(float))
    cov, sigma = covariance_from_normal(normal_inliers, float(np.sum(residuals[inlier_rows] ** 2)),
                                        int(inlier_rows.sum()))
    std = np.full(space.size, np.nan)
    std[space.free] = np.sqrt(np.diag(cov))
    # without outliers the inlier weights are all 1: the same matrix (one pass over the data less)
    normal_all = (
        normal_inliers
        if inlier_points.all()
        else measurement_all.normal_equations(vector)[0]
    )
    condition, o1, _ = regressor_conditioning(normal_all, observations.measurement_count)
    baseline_all = measurement_all.errors(baseline.vector)
    compliance_estimated = bool(space.free[compliance_part].any())
    effective = compliance_estimated and not nominal.has_inertials
    model = calibrated_model(nominal, state, observations.marker_names,
                             mass_model if effective else None)
    if effective:
        notes.append(
            "no inertial data in the nominal model: the gravity torques come from the lumped-mass "
            "estimate "
            "from the DH lengths, so the compliances are effective values (right deflections, not "
            "physical "
            "stiffnesses); the calibrated model carries those estimated inertials"
        )
    implausible, plausibility = plausibility_warnings(
        state, start_state, vector, std, space, options
    )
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
    # the samples as calibrated: q0 - qdot delta, without velocities (so the result's space and
    # vector reproduce errors_after from them, and the delay is not applied twice)
    as_calibrated = MarkerObservations(
        delayed_angles(measurement_all, state),
        observations.positions,
        observations.marker_names,
        observations.timestamps_ns,
    )
    result = CalibrationResult(
        model=model,
        nominal=nominal,
        state=state,
        start_state=start_state,
        space=space,
        vector=vector,
        std=std,
        covariance=cov,
        sigma=sigma,
        identifiability=identifiability,
        condition_number=condition,
        observability_index=o1,
        start_method=start_method,
        cpa=cpa,
        errors_before=ErrorStatistics.of(baseline_all),
        errors_after=ErrorStatistics.of(-residuals.reshape(-1, 3)),
        holdout_before=holdout_before,
        holdout_after=holdout_after,
        training_samples=int(training.size),
        holdout_samples=int(held_out.size),
        inliers=int(inlier_points.sum()),
        outliers=int((~inlier_points).sum()),
        solver=final,
        training_solver=training_fit,
        time_s=time.perf_counter() - began,
        observations=as_calibrated,
        baseline_vector=baseline.vector,
        warnings=warnings,
        implausible=implausible,
        input_observations=observations,
        dropped_markers=dropped,
        notes=notes,
        velocity_source=velocity_source,
        samples_with_velocity=samples_with_velocity,
        gravity_torques=torques,
        holdout_geometric=holdout_geometric,
        model_selection=selection,
        effective_compliance=effective,
        held_out_indices=held_out)
    say(f"done in {result.time_s:.2f} s: RMS {result.errors_before.rms * 1000:.3f} mm before, "
        f"{result.errors_after.rms * 1000:.3f} mm after")
    return result
