"""The directory ``powerball view calibration DIR`` reads, and how to write it.

``DIR`` is the output directory of ``powerball calibrate`` plus one file with
the samples (SI units: m, rad, integer ns)::

    DIR/model_calibrated.yaml  model file of the calibrated arm (required; written by powerball
                               calibrate)
    DIR/model_nominal.yaml     model file of the nominal arm (optional; else the nominal DH table of
                               report.json on the calibrated model, else the embedded nominal)
    DIR/report.json            powerball calibrate's report (optional): transform_world_to_camera,
                               marker_offsets_in_flange, model.dh_table_nominal,
                               circle_point_analysis.axes (camera frame) and nominal_fit
                               (transform_world_to_camera, marker_offsets_in_flange of the
                               nominal-DH fit, for the nominal error calibrate prints) are used
                               from it
    DIR/samples.npz            NumPy archive (required):
        q                        (N, 6) float, joint angles, rad
        marker_names             (K,) str
        positions_camera         (N, K, 3) float, measured marker positions in the tracker frame, m,
                                 NaN = marker lost (needs transform_world_to_camera, here or in
                                 report.json)
          or positions_world     (N, K, 3) the same already in the world frame
        timestamps_ns            (N,) int64, optional
        transform_world_to_camera (4, 4), optional (p_camera = T_world_to_camera p_world)
        marker_offsets           (K, 3) optional if report.json has marker_offsets_in_flange
        nominal_marker_offsets   (K, 3) optional (default: report.json's nominal_fit, else
                                 marker_offsets)
        q_given                  (N, 6) optional, joint angles as given (before the residual
                                 delay), for the nominal prediction (default: q)
        transform_nominal_fit_to_world (4, 4) optional (default: from report.json's nominal_fit,
                                 else identity)
        axis_joints (J,) int, axis_points_world (J, 3), axis_directions_world (J, 3): optional
                                 CPA axes (override report.json's)

Arrays in ``samples.npz`` take precedence over ``report.json``.
:func:`powerball_pin.calibration.report.save_samples` writes ``samples.npz`` (``powerball
calibrate`` does);
:func:`save_calibration_view_data` writes a whole directory from a
:class:`CalibrationViewData`; :func:`view_data_from_result` builds one from
the pipeline's ``CalibrationResult``.
"""

from __future__ import annotations

import contextlib
import os
import zipfile
import zlib
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..atomic_output import atomic_file
from ..calibration.report import SAMPLES_FILE
from ..errors import VisualizationError
from ..input_files import ARCHIVE_BYTES, InputFileError, open_input
from ..model.input_limits import InputLimitError, read_document
from ..model.model_file import load_model, save_model
from ..model.robot_model import RobotModel
from .calibration_data import (
    AxisLine,
    CalibrationViewData,
    ParameterChange,
    camera_to_world,
    nominal_fit_to_world,
    parameter_changes,
    view_data_from_result,
)

__all__ = [
    "camera_to_world",
    "load_calibration_view_data",
    "save_calibration_view_data",
    "view_data_from_result",
]

CALIBRATED_FILE = "model_calibrated.yaml"
NOMINAL_FILE = "model_nominal.yaml"
REPORT_FILE = "report.json"


def save_calibration_view_data(directory: str | Path, data: CalibrationViewData) -> Path:
    """Write ``data`` as a directory the view reads (world-frame samples).

    Args:
        directory: created if missing; its calibration files are replaced.
        data: the view data.

    Returns:
        The directory.

    Raises:
        OSError: a file cannot be written.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    save_model(
        data.calibrated,
        directory / CALIBRATED_FILE,
        header="calibrated model (powerball view calibration)",
    )
    save_model(
        data.nominal, directory / NOMINAL_FILE, header="nominal model (powerball view calibration)"
    )
    # Any: np.savez_compressed's **kwds share their type with its allow_pickle: bool
    arrays: dict[str, Any] = {
        "q": data.q,
        "positions_world": data.measured_positions,
        "marker_names": np.array(data.marker_names, dtype=str),
        "marker_offsets": data.marker_offsets,
        "nominal_marker_offsets": data.nominal_marker_offsets,
        "q_given": data.nominal_q,
        "transform_nominal_fit_to_world": data.transform_nominal_fit_to_world,
    }
    if data.timestamps_ns is not None:
        arrays["timestamps_ns"] = data.timestamps_ns
    if data.axes:
        arrays["axis_joints"] = np.array([a.joint for a in data.axes], dtype=np.int64)
        arrays["axis_points_world"] = np.array([a.point for a in data.axes])
        arrays["axis_directions_world"] = np.array([a.direction for a in data.axes])
    with atomic_file(directory / SAMPLES_FILE, "wb") as handle:
        np.savez_compressed(handle, **arrays)
    return directory


def _read_report(path: Path) -> dict:
    if not os.path.lexists(path):
        return {}
    try:
        report = read_document(path, "json")  # bounded: regular file, size, depth, strict JSON
    except InputFileError as error:
        raise VisualizationError(str(error)) from None
    except InputLimitError as error:
        raise VisualizationError(f"{path}: not valid JSON ({error})") from None
    if not isinstance(report, dict):
        raise VisualizationError(f"{path}: expected a JSON object")
    return report


def _report_axes(report: dict, camera: NDArray | None, path: Path) -> tuple[AxisLine, ...]:
    cpa = report.get("circle_point_analysis") or {}
    entries = cpa.get("axes") or {}
    if not entries:
        return ()
    if camera is None:
        raise VisualizationError(
            f"{path}: circle_point_analysis axes are in the camera frame but there is no "
            "transform_world_to_camera"
        )
    axes = []
    for key, entry in sorted(entries.items()):
        try:
            joint = int(str(key).removeprefix("joint_"))
            point = camera_to_world(entry["point_in_camera_m"], camera)
            direction = np.asarray(entry["direction_in_camera"], dtype=float) @ camera[:3, :3]
            axes.append(AxisLine(joint, point, direction))
        except (KeyError, TypeError, ValueError) as error:
            raise VisualizationError(
                f"{path}: circle_point_analysis axis {key!r}: {error}"
            ) from None
    return tuple(axes)


def _optional(archive, key: str):
    return archive[key] if key in archive.files else None


@contextlib.contextmanager
def _samples_archive(path: Path) -> Iterator[Any]:
    """``np.load`` of ``samples.npz``; a damaged or truncated archive (e.g. a full disk) is one line
    naming it."""
    try:
        with open_input(path, ARCHIVE_BYTES) as handle:
            with np.load(handle, allow_pickle=False) as archive:
                yield archive
    except InputFileError as error:
        raise VisualizationError(str(error)) from None
    except VisualizationError:
        raise
    except (zipfile.BadZipFile, EOFError, zlib.error, ValueError) as error:
        raise VisualizationError(
            f"{path}: damaged or cut short ({error}); run powerball calibrate again"
        ) from None


def _nominal_fit(archive, report: dict, names: tuple[str, ...], camera: NDArray | None, path: Path,
                 ) -> tuple[NDArray | None, NDArray | None]:
    """Marker offsets and world pose of the nominal fit: from samples.npz, else report.json's
    ``nominal_fit``."""
    offsets = _optional(archive, "nominal_marker_offsets")
    fit = _optional(archive, "transform_nominal_fit_to_world")
    entry = report.get("nominal_fit") or {}
    if not entry:
        return offsets, fit
    try:
        if offsets is None:
            table = entry["marker_offsets_in_flange"]
            offsets = np.array([table[n] for n in names], dtype=float)
        if fit is None and camera is not None:
            fit = nominal_fit_to_world(
                camera, np.asarray(entry["transform_world_to_camera"], dtype=float)
            )
    except (KeyError, TypeError, ValueError) as error:
        raise VisualizationError(f"{path}: nominal_fit: {error!r}") from None
    return offsets, fit


def load_calibration_view_data(directory: str | Path) -> CalibrationViewData:
    """Read the directory described above; errors name the file and the problem.

    Args:
        directory: the output directory of ``powerball calibrate`` (or of
            :func:`save_calibration_view_data`).

    Returns:
        The view data (positions in the world frame).

    Raises:
        OSError: not a directory, or the calibrated model or samples file missing.
        VisualizationError: arrays missing or of the wrong shape, a bad report.
        ModelFileError: a model file that does not parse.
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise OSError(
            f"{directory}: not a directory (expected the output directory of powerball calibrate)"
        )
    calibrated_path = directory / CALIBRATED_FILE
    if not calibrated_path.exists():
        raise OSError(
            f"{calibrated_path}: missing (the calibrated model file written by powerball calibrate)"
        )
    calibrated = load_model(calibrated_path)
    report_path = directory / REPORT_FILE
    report = _read_report(report_path)
    nominal = _nominal_model(directory, calibrated, report, report_path)

    samples = directory / SAMPLES_FILE
    if not samples.exists():
        raise OSError(
            f"{samples}: missing (joint angles and measured marker positions; see "
            "powerball_pin.calibration.report.save_samples; powerball calibrate writes it)"
        )
    with _samples_archive(samples) as archive:
        missing = [key for key in ("q", "marker_names") if key not in archive.files]
        if missing:
            raise VisualizationError(
                f"{samples}: missing array {', '.join(missing)} (has "
                f"{', '.join(sorted(archive.files))})"
            )
        names = tuple(str(n) for n in archive["marker_names"])
        camera, positions, offsets = _camera_positions_offsets(
            archive, report, names, directory, samples
        )
        nominal_offsets, fit = _nominal_fit(archive, report, names, camera, report_path)
        try:
            data = CalibrationViewData(
                calibrated,
                nominal,
                archive["q"],
                positions,
                names,
                offsets,
                nominal_offsets,
                timestamps_ns=_optional(archive, "timestamps_ns"),
                nominal_q=_optional(archive, "q_given"),
                transform_nominal_fit_to_world=fit,
            )
        except ValueError as error:
            raise VisualizationError(f"{samples}: {error}") from None
        axes = _axes(archive, report, camera, samples, report_path)
    return replace(data, axes=axes, parameters=_report_parameters(report, report_path))


def _nominal_model(directory: Path, calibrated: RobotModel, report: dict,
                   report_path: Path) -> RobotModel:
    """The nominal model: its file beside the calibration, else the report's nominal DH table on
    the calibrated model, else the embedded Powerball."""
    if (directory / NOMINAL_FILE).exists():
        return load_model(directory / NOMINAL_FILE)
    if "dh_table_nominal" in (report.get("model") or {}):
        try:
            return calibrated.with_dh_table(
                np.asarray(report["model"]["dh_table_nominal"], dtype=float)
            )
        except ValueError as error:
            raise VisualizationError(f"{report_path}: model.dh_table_nominal: {error}") from None
    return load_model(None)


def _camera_positions_offsets(archive, report: dict, names: tuple[str, ...], directory: Path,
                              samples: Path) -> tuple:
    """The camera pose (4x4 or None), the measured positions in the world frame (m) and the
    marker offsets in the flange frame (m), from the samples archive or the report."""
    camera = _optional(archive, "transform_world_to_camera")
    if camera is None and "transform_world_to_camera" in report:
        camera = report["transform_world_to_camera"]
    if camera is not None:
        camera = np.asarray(camera, dtype=float)
        if camera.shape != (4, 4) or not np.all(np.isfinite(camera)):
            raise VisualizationError(
                f"{directory}: transform_world_to_camera must be a finite 4x4 matrix"
            )
    positions = _optional(archive, "positions_world")
    if positions is None:
        if "positions_camera" not in archive.files:
            raise VisualizationError(f"{samples}: needs positions_world or positions_camera")
        if camera is None:
            raise VisualizationError(
                f"{samples}: positions_camera needs transform_world_to_camera "
                f"(in {SAMPLES_FILE} or {REPORT_FILE})"
            )
        positions = camera_to_world(archive["positions_camera"], camera)
    offsets = _optional(archive, "marker_offsets")
    if offsets is None:
        table = report.get("marker_offsets_in_flange") or {}
        unknown = [n for n in names if n not in table]
        if unknown:
            raise VisualizationError(
                f"{samples}: no marker_offsets, and {REPORT_FILE} has no "
                "marker_offsets_in_flange "
                f"for {', '.join(unknown)}"
            )
        offsets = np.array([table[n] for n in names], dtype=float)
    return camera, positions, offsets


def _axes(archive, report: dict, camera, samples: Path, report_path: Path) -> tuple:
    """The CPA axis lines (world frame) from the samples archive, else from the report."""
    if "axis_joints" in archive.files:
        try:
            axes = tuple(
                AxisLine(int(j), p, d)
                for j, p, d in zip(
                    archive["axis_joints"],
                    archive["axis_points_world"],
                    archive["axis_directions_world"],
                    strict=True,
                )
            )
        except (KeyError, ValueError) as error:
            raise VisualizationError(f"{samples}: CPA axes: {error}") from None
    else:
        axes = _report_axes(report, camera, report_path)
    return axes


def _report_parameters(report: dict, path: Path) -> tuple[ParameterChange, ...]:
    """The ``parameters`` of report.json as changes from their start (none without them)."""
    entries = report.get("parameters") or []
    try:
        names, units, values, starts = (
            [entry[key] for entry in entries] for key in ("name", "unit", "value", "start")
        )
        stds = [entry.get("std") for entry in entries]
        return parameter_changes(names, units, values, starts, stds)
    except (KeyError, TypeError, ValueError, AttributeError) as error:
        raise VisualizationError(f"{path}: parameters: {error!r} in an entry") from None
