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
from typing import TYPE_CHECKING, Any

import numpy as np

from ..atomic_output import atomic_file, write_text_atomic
from ..model.model_file import model_to_yaml
from ..model.urdf import urdf_from_model
from .pipeline import CalibrationResult
from .summary import selection_lines, summary_lines

if TYPE_CHECKING:
    from .plot_jobs import PlotWorkers

__all__ = ["report_dict", "save_samples", "selection_lines", "summary_lines", "write_outputs"]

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


def write_outputs(
    result: CalibrationResult,
    directory: str | Path,
    delay_s: float | None = None,
    sample_summary: Any = None,
    source: dict[str, Any] | None = None,
    plots: bool = True,
    plot_workers: int | PlotWorkers | None = None,
) -> dict[str, Path]:
    """Write the model file, URDF, report.json, the nominal model, samples.npz and the plots.

    Args:
        result: a calibration result.
        directory: the output directory (created if missing).
        delay_s: the synchronisation delay (s) the samples were built with, or None.
        sample_summary: the synchronisation summary, or None.
        source: where the data came from, or None.
        plots: also write the PNG plots of :mod:`.plots`.
        plot_workers: :class:`.plot_jobs.PlotWorkers` started earlier, or the number of
            processes drawing the plots while the other files are written (None: two where two
            CPUs are available; :func:`.plot_jobs.start_plots`).

    Returns:
        The paths written, by kind ("model", "urdf", "report", ...).

    Raises:
        OSError: a file cannot be written.
        CalibrationError: a plot could not be drawn.
    """
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    drawing = None
    if plots:  # drawn by worker processes while this one writes the rest
        from .plot_jobs import start_plots

        drawing = start_plots(result, out, plot_workers)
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
    if drawing is not None:
        paths.update(drawing.wait())
        report["plots"] = sorted(p.name for p in paths.values() if p.suffix == ".png")
    write_text_atomic(
        paths["report"], json.dumps(_json_safe(report), indent=2, allow_nan=False) + "\n"
    )
    return paths
