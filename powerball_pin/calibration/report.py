"""``report.json`` and the output directory of a calibration.

Files: ``model_calibrated.yaml`` (model file, calibrated DH values, nominal
limits and frames), ``robot_calibrated.urdf`` (generated from it, Pinocchio
loadable), ``model_nominal.yaml`` (the start), ``samples.npz`` (the samples used,
for ``powerball view calibration``), ``report.json`` and, unless disabled, the
PNG plots of :mod:`.plots`. All numbers SI (m, rad, s); degrees only in ``*_deg`` keys.
``report.json`` ``delay_refinement``: the residual delay delta and its standard
deviation (s), ``refined_delay_s`` = ``delay_s`` + delta, the velocity source,
or the reason it was fixed. ``deflection`` (see :func:`deflection_dict`): the
compliance (rad/Nm) and stiffness (Nm/rad) of each joint with standard
deviations, the Hayati betas, the torque source; ``model_selection``: the
k-fold cross-validated errors of the candidate models and the test;
``held_out``: ``before`` (nominal geometry), ``geometric`` (DH only, no beta,
no compliance) and ``after`` (the chosen model), side by side.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic_output import atomic_file, write_text_atomic
from ..model.model_file import model_to_yaml
from ..model.urdf import urdf_from_model
from .pipeline import CalibrationResult

MODEL_FILE = "model_calibrated.yaml"
URDF_FILE = "robot_calibrated.urdf"
REPORT_FILE = "report.json"
NOMINAL_FILE = "model_nominal.yaml"
SAMPLES_FILE = "samples.npz"


def save_samples(
    path: str | Path,
    q: Any,
    positions_camera: Any,
    marker_names: Any,
    timestamps_ns: Any = None,
    transform_world_to_camera: Any = None,
    q_given: Any = None,
) -> Path:
    """Write ``samples.npz`` (uncompressed: measured floats hardly compress): the samples a
    calibration used; read by ``powerball view calibration``.

    Args:
        path: the file.
        q: (N, 6) rad, as calibrated (with the residual delay applied).
        positions_camera: (N, K, 3) m in the tracker frame, NaN = lost.
        marker_names: (K,) names.
        timestamps_ns: (N,) int64 ns, or None.
        transform_world_to_camera: (4, 4), or None.
        q_given: (N, 6) rad, the joint angles as given (before the residual delay), for the
            nominal error; or None.

    Returns:
        The path written (atomically: a temporary name renamed when complete).

    Raises:
        OSError: the file cannot be written (e.g. a full disk); nothing is left under ``path``.
    """
    # Any: np.savez's **kwds share their type with its allow_pickle: bool
    arrays: dict[str, Any] = {
        "q": np.asarray(q, dtype=float),
        "positions_camera": np.asarray(positions_camera, dtype=float),
        "marker_names": np.array([str(n) for n in marker_names], dtype=str),
    }
    if timestamps_ns is not None:
        arrays["timestamps_ns"] = np.asarray(timestamps_ns, dtype=np.int64)
    if q_given is not None:
        arrays["q_given"] = np.asarray(q_given, dtype=float)
    if transform_world_to_camera is not None:
        arrays["transform_world_to_camera"] = np.asarray(transform_world_to_camera, dtype=float)
    path = Path(path)
    with atomic_file(path, "wb") as handle:
        # stored, not deflated: measured floats hardly compress (176 MB -> 158 MB at 1 M samples)
        # and deflating them took 6.4 s
        np.savez(handle, **arrays)
    return path


def _json_safe(value: Any) -> Any:
    """NaN and infinities (e.g. the statistics of an empty held-out set) become null: strict JSON.
    """
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {key: _json_safe(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(item) for item in value]
    return value


def _finite(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


def deflection_dict(result: CalibrationResult) -> dict[str, Any]:
    """The ``deflection`` entry of ``report.json``.

    Args:
        result: a calibration result.

    Returns:
        The equations, the torque source, and per joint the compliance (rad/Nm), stiffness (Nm/rad)
        and beta (rad) with their standard deviations or the reasons they are fixed, and the range
        of the gravity torque (N m) over the samples.
    """
    fixed = result.identifiability.fixed_reasons
    torques = result.gravity_torques
    joints = []
    for j in range(6):
        c, c_std = float(result.compliance[j]), result.compliance_std[j]
        b, b_std = float(result.beta[j]), result.beta_std[j]
        entry: dict[str, Any] = {"joint": j + 1, "compliance_rad_per_Nm": c,
                                 "compliance_estimated": bool(np.isfinite(c_std)),
                                 "beta_rad": b, "beta_estimated": bool(np.isfinite(b_std))}
        if torques is not None:
            entry["gravity_torque_range_Nm"] = [
                float(torques[:, j].min()),
                float(torques[:, j].max()),
            ]
        if np.isfinite(c_std):
            entry["compliance_std_rad_per_Nm"] = float(c_std)
            if c > 0:
                entry["stiffness_Nm_per_rad"] = 1.0 / c
                entry["stiffness_std_Nm_per_rad"] = float(c_std) / c**2
        else:
            entry["compliance_fixed_reason"] = fixed.get(f"compliance_{j + 1}", "")
        if np.isfinite(b_std):
            entry["beta_std_rad"] = float(b_std)
        else:
            entry["beta_fixed_reason"] = fixed.get(f"beta_{j + 1}", "")
        joints.append(entry)
    return {
        "model": "q_eff = q - C g(q) + h(q) - qdot delta (h: joint_harmonics); g(q) = gravity "
                 "torque holding the arm "
                 "(Pinocchio generalized "
        "gravity, gravity along world -z), recomputed at the calibrated geometry until the "
        "compliances move less than their standard deviation; "
        "T_i = Rz(q_i + theta_offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i) Ry(beta_i)",
        "torques_from": (
            "lumped-mass estimate from the DH lengths (compliances are effective values)"
            if result.effective_compliance
            else "the nominal model's inertials and payload"
        ),
        "effective_compliance": result.effective_compliance,
        "gravity_iterations": result.gravity_iterations,
        "joints": joints,
    }


def harmonics_dict(result: CalibrationResult) -> dict[str, Any]:
    """The ``joint_harmonics`` entry of ``report.json``.

    Args:
        result: a calibration result.

    Returns:
        The equation and, per joint, ``sin_rad`` and ``cos_rad`` (s_j, c_j), their standard
        deviations (null where fixed), the amplitude ``sqrt(s^2 + c^2)`` (rad), whether they were
        estimated and the reason where not.
    """
    fixed = result.identifiability.fixed_reasons
    values, std = result.harmonics, result.harmonics_std
    joints = []
    for j in range(6):
        estimated = bool(np.isfinite(std[j]).any())
        entry: dict[str, Any] = {
            "joint": j + 1, "sin_rad": float(values[j, 0]), "cos_rad": float(values[j, 1]),
            "sin_std_rad": _finite(std[j, 0]), "cos_std_rad": _finite(std[j, 1]),
            "amplitude_rad": float(np.hypot(values[j, 0], values[j, 1])), "estimated": estimated,
        }
        if not estimated:
            entry["fixed_reason"] = fixed.get(
                f"harmonic_sin_{j + 1}", "not in the parameter space (--harmonics none)"
            )
        joints.append(entry)
    return {
        "model": "q_eff,j = q_j + harmonic_sin_j sin(q_j) + harmonic_cos_j cos(q_j) (rad; q the "
                 "recorded angle), beside the compliance term of deflection.model",
        "in_parameter_space": result.space.harmonic_slice is not None,
        "joints": joints,
    }


def _nominal_fit(result: CalibrationResult) -> dict[str, Any]:
    """Camera pose and marker offsets fitted with the nominal DH values (errors_all_samples.before).
    """
    baseline = result.space.unpack(result.baseline_vector)
    return {"transform_world_to_camera": baseline.transform_world_to_camera.tolist(),
            "marker_offsets_in_flange": {name: baseline.marker_offsets[k].tolist()
                                         for k, name in enumerate(result.space.marker_names)}}


def _delay_dict(result: CalibrationResult, delay_s: float | None) -> dict[str, Any]:
    """The ``delay_refinement`` entry of ``report.json``."""
    residual, residual_std = result.delay_residual_s, result.delay_residual_std_s
    return {
        "estimated": result.delay_estimated,
        "model": "q = q0 - qdot * delta (first order); true delay = delay_s + delta",
        "residual_s": residual,
        "std_s": None if residual_std is None else _finite(residual_std),
        "refined_delay_s": None
        if residual is None or delay_s is None
        else float(delay_s + residual),
        "velocity_source": result.velocity_source,
        "samples_with_velocity": result.samples_with_velocity,
        "samples_without_velocity": result.observations.sample_count - result.samples_with_velocity,
        "fixed_reason": result.delay_fixed_reason,
    }


def report_dict(result: CalibrationResult, delay_s: float | None = None, sample_summary: Any = None,
                source: dict[str, Any] | None = None) -> dict[str, Any]:
    """The content of ``report.json`` (SI units; NaN and infinities become null).

    Args:
        result: a calibration result.
        delay_s: the synchronisation delay (s) the samples were built with, or None.
        sample_summary: the synchronisation summary (``SampleSummary``), or None.
        source: where the data came from (e.g. dataset directory and sequence), or None.

    Returns:
        A JSON-ready dict (see docs/calibration.md for the keys).
    """
    space = result.space
    nominal_vector = space.pack(result.start_state)
    parameters = []
    for i, name in enumerate(space.names):
        entry = {"name": name, "unit": space.unit(i), "value": float(result.vector[i]),
                 "start": float(nominal_vector[i]), "free": bool(space.free[i])}
        if space.free[i]:
            entry["std"] = _finite(result.std[i])
        else:
            entry["fixed_reason"] = result.identifiability.fixed_reasons.get(name, "")
        parameters.append(entry)
    delay_refinement = _delay_dict(result, delay_s)
    held = {
        "samples": result.holdout_samples,
        "before": result.holdout_before.to_dict(),
        "geometric": None
        if result.holdout_geometric is None
        else result.holdout_geometric.to_dict(),
        "after": result.holdout_after.to_dict(),
        "before_means": "nominal model",
        "geometric_means": "DH values fitted, no beta, no compliance, no harmonics",
        "after_means": "the chosen model (see model_selection)",
    }
    report = {
        "format": "powerball-calibration-report", "version": 1,
        "units": {"length": "m", "angle": "rad", "time": "s"},
        "model": {"nominal": result.nominal.name, "calibrated": result.model.name,
                  "dh_table_calibrated": result.state.dh_table.tolist(),
                  "dh_table_nominal": result.nominal.dh_table().tolist(),
                  "dh_columns": ["theta_offset", "d", "a", "alpha"]},
        "transform_world_to_camera": result.transform_world_to_camera.tolist(),
        "marker_offsets_in_flange": {name: result.marker_offsets[k].tolist()
                                     for k, name in enumerate(space.marker_names)},
        "parameters": parameters,
        "fixed_parameters": result.identifiability.fixed_reasons,
        "identifiability": result.identifiability.to_dict(),
        "condition_number": _finite(result.condition_number),
        "observability_index_O1": _finite(result.observability_index),
        "residual_sigma_m": result.sigma,
        "errors_all_samples": {
            "before": result.errors_before.to_dict(),
            "after": result.errors_after.to_dict(),
            "before_means": "nominal DH with the camera pose and marker offsets fitted",
        },
        "nominal_fit": _nominal_fit(result),
        "held_out": held,
        "start": result.start_method,
        "circle_point_analysis": None if result.cpa is None else result.cpa.to_dict(),
        "samples": {
            "used": result.observations.sample_count,
            "marker_positions": result.observations.measurement_count,
            "training": result.training_samples,
            "held_out": result.holdout_samples,
            "inliers": result.inliers,
            "outliers": result.outliers,
            "dropped_markers": result.dropped_markers,
            "synchronisation": None if sample_summary is None else str(sample_summary),
        },
        "delay_s": delay_s,
        "delay_refinement": delay_refinement,
        "deflection": deflection_dict(result),
        "joint_harmonics": harmonics_dict(result),
        "model_selection": None
        if result.model_selection is None
        else result.model_selection.to_dict(),
        "repeatability": None if result.repeatability is None else result.repeatability.to_dict(),
        "data_kind": "static poses" if result.static else "continuous run",
        "solver": {
            "name": "levenberg-marquardt",
            "iterations": result.solver.iterations,
            "training_iterations": result.training_solver.iterations,
            "converged": result.solver.converged,
            "message": result.solver.message,
        },
        "time_s": result.time_s,
        "warnings": result.warnings,
        "notes": result.notes,
    }
    if source:
        report["source"] = source
    return report


def selection_lines(result: CalibrationResult) -> list[str]:
    """What was estimated beyond the geometry and why, and the chosen and geometric models on the
    same held-out samples.

    Args:
        result: a calibration result.

    Returns:
        Lines: the estimated terms with their reason (the auto choice with its test, p-values and
        groups, or the explicit request), the measured repeatability, the held-out comparison.
    """
    lines = []
    selection = result.model_selection
    if selection is not None:
        estimated = ", ".join(selection.estimated) or "none"
        why = []
        if selection.explicit:
            why.append("asked for: " + ", ".join(selection.explicit))
        if selection.mode == "auto":
            tested = []
            for family in [c.name.rsplit(" + ", 1)[-1] for c in selection.candidates
                           if c.p_value is not None and not c.name.startswith("pruning")]:
                scores = [c for c in selection.candidates if c.name.endswith(f" + {family}")]
                verdict = "kept" if family in selection.chosen else "not kept"
                entry = f"{family} {verdict} (p = {scores[-1].p_value:.2g})"
                if entry not in tested:
                    tested.append(entry)
            why.append(
                f"auto: {', '.join(tested)}; signed-rank test over {selection.groups} "
                f"{selection.group_kind}, alpha {selection.alpha:g}, smallest reachable p "
                f"{selection.smallest_reachable_p:.2g}"
            )
        elif selection.mode == "skipped":
            why.append("the model selection was skipped (see notes)")
        lines.append(f"terms estimated beyond the geometry: {estimated}"
                     + (f" ({'; '.join(why)})" if why else ""))
    spread = result.repeatability
    if spread is not None and spread.sigma_m is not None:
        lines.append(f"repeatability: {spread.sigma_m * 1e3:.4f} mm per axis from "
                     f"{spread.repeated_poses} repeatedly read poses ({spread.readings} readings "
                     f"of {spread.poses} poses)")
    if result.holdout_geometric is not None and result.holdout_samples:
        lines.append(
            f"held-out ({result.holdout_samples} samples, {result.holdout_after.count} points, "
            f"the same for both): geometric model RMS {result.holdout_geometric.rms * 1e3:.3f} "
            f"mm (max {result.holdout_geometric.maximum * 1e3:.3f}), chosen model RMS "
            f"{result.holdout_after.rms * 1e3:.3f} mm "
            f"(max {result.holdout_after.maximum * 1e3:.3f})"
        )
    return lines


def summary_lines(result: CalibrationResult) -> list[str]:
    """A short human summary for the terminal.

    Args:
        result: a calibration result.

    Returns:
        Lines without newlines: samples, free and fixed parameters, RMS before/after, held-out
        errors, model selection, residual delay, the change of every DH value (mm, rad) and the
        warnings.
    """
    reasons = result.identifiability.fixed_reasons
    physics = [name for name in reasons if name.startswith(("beta_", "compliance_"))]
    fixed = ", ".join(name for name in reasons if name not in physics)
    # the beta / compliance entries that do not apply or were not kept: counted, named in the report
    if physics:
        fixed += f" (and {len(physics)} beta/compliance entries, reasons in report.json)"
    lines = [
        f"samples: {result.observations.sample_count} ({result.observations.measurement_count} "
        "marker positions, "
        f"{result.outliers} outliers), start from {result.start_method.replace('_', ' ')}",
        f"free parameters: {int(result.space.free.sum())}; fixed at nominal: {fixed}",
        f"RMS error: {result.errors_before.rms * 1e3:.3f} mm nominal -> "
        f"{result.errors_after.rms * 1e3:.3f} mm "
        + (
            f"calibrated; held-out {result.holdout_before.rms * 1e3:.3f} -> "
            f"{result.holdout_after.rms * 1e3:.3f} mm "
            f"(max {result.holdout_after.maximum * 1e3:.3f} mm)"
            if result.holdout_samples
            else "calibrated; no held-out samples (holdout fraction 0)"
        ),
        f"condition number {result.condition_number:.1f}, O1 {result.observability_index:.3g}, "
        f"{result.solver.iterations} iteration{'' if result.solver.iterations == 1 else 's'}, "
        f"{result.time_s:.2f} s",
    ]
    lines += selection_lines(result)
    for j in np.flatnonzero(np.isfinite(result.compliance_std)):
        c, c_std = result.compliance[j], result.compliance_std[j]
        stiffness = f", stiffness {1 / c:.4g} Nm/rad" if c > 0 else ""
        lines.append(f"  joint {j + 1} compliance {c:.4g} +- {c_std:.2g} rad/Nm{stiffness}"
                     + (" (effective: lumped masses)" if result.effective_compliance else ""))
    for b in np.flatnonzero(np.isfinite(result.beta_std)):
        lines.append(
            f"  beta_{b + 1} {result.beta[b]:+.4g} +- {result.beta_std[b]:.2g} rad (Hayati, "
            "parallel axes)"
        )
    for j in np.flatnonzero(np.isfinite(result.harmonics_std).any(axis=1)):
        (s, c), (s_std, c_std) = result.harmonics[j] * 1e3, result.harmonics_std[j] * 1e3
        lines.append(f"  joint {j + 1} harmonic error {s:+.4g} sin q + {c:+.4g} cos q mrad "
                     f"(+- {s_std:.2g}, {c_std:.2g} mrad; amplitude {np.hypot(s, c):.3g} mrad)")
    residual_s, residual_std_s = result.delay_residual_s, result.delay_residual_std_s
    if residual_s is not None and residual_std_s is not None:  # the delay was estimated
        lines.append(
            f"residual delay: {residual_s * 1e3:+.3f} ms +- "
            f"{residual_std_s * 1e3:.2g} ms "  # 2 significant digits: sub-microsecond at 1M samples
            f"(velocities from {result.velocity_source}, {result.samples_with_velocity} samples)"
        )
    else:
        lines.append(f"residual delay: not estimated ({result.delay_fixed_reason})")
    table, nominal = result.state.dh_table, result.nominal.dh_table()
    std = result.std[:24].reshape(6, 4)
    for i in range(6):
        cells = []
        for c, label in enumerate(("theta", "d", "a", "alpha")):
            scale, unit = (1.0, "rad") if c in (0, 3) else (1e3, "mm")
            delta = (table[i, c] - nominal[i, c]) * scale
            spread = "fixed" if math.isnan(std[i, c]) else f"+-{std[i, c] * scale:.2g}"
            cells.append(f"{label} {delta:+.4g} {unit} ({spread})")
        lines.append(f"  joint {i + 1} change: " + ", ".join(cells))
    lines += [f"warning: {w}" for w in result.warnings]
    return lines


def write_outputs(
    result: CalibrationResult,
    directory: str | Path,
    delay_s: float | None = None,
    sample_summary: Any = None,
    source: dict[str, Any] | None = None,
    plots: bool = True,
) -> dict[str, Path]:
    """Write the model file, URDF, report.json, the nominal model, samples.npz and the plots.

    Args:
        result: a calibration result.
        directory: the output directory (created if missing).
        delay_s: the synchronisation delay (s) the samples were built with, or None.
        sample_summary: the synchronisation summary, or None.
        source: where the data came from, or None.
        plots: also write the PNG plots of :mod:`.plots`.

    Returns:
        The paths written, by kind ("model", "urdf", "report", ...).

    Raises:
        OSError: a file cannot be written.
    """
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"model": out / MODEL_FILE, "urdf": out / URDF_FILE, "report": out / REPORT_FILE}
    header = (f"Calibrated by powerball calibrate from {result.observations.sample_count} samples; "
              f"held-out RMS {result.holdout_after.rms * 1e3:.3f} mm")
    write_text_atomic(paths["model"], model_to_yaml(result.model, header))
    write_text_atomic(paths["urdf"], urdf_from_model(result.model))
    paths["nominal_model"] = out / NOMINAL_FILE
    write_text_atomic(
        paths["nominal_model"],
        model_to_yaml(result.nominal, "Nominal model the calibration started from"),
    )
    observations = result.observations
    paths["samples"] = save_samples(
        out / SAMPLES_FILE,
        observations.q,
        observations.positions,
        observations.marker_names,
        observations.timestamps_ns,
        q_given=None if result.input_observations is None else result.input_observations.q,
    )
    report = report_dict(result, delay_s, sample_summary, source)
    if plots:
        from .plots import write_plots

        for name, path in write_plots(result, out).items():
            paths[name] = path
        report["plots"] = sorted(p.name for p in paths.values() if p.suffix == ".png")
    write_text_atomic(
        paths["report"], json.dumps(_json_safe(report), indent=2, allow_nan=False) + "\n"
    )
    return paths
