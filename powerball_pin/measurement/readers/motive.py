"""OptiTrack Motive CSV export (File > Export Tracking Data > CSV, with "Header information" on).

Layout (as Motive's CSV export documentation describes it)::

    Format Version,1.23,Take Name,...,Export Frame Rate,120.000000,
        Capture Start Time,2023-11-14 11.13.20.000 PM,...,Rotation Type,Quaternion,
        Length Units,Millimeters,Coordinate Space,Global
    <blank>
    ,Type,Marker,Marker,Marker,Rigid Body,... (Rigid Body, Rigid Body Marker, Marker, Bone, ...)
    ,Name,tool:m1,tool:m1,tool:m1,tool,...
    ,ID,1,1,1,2,...
    ,,Position,Position,Position,Rotation,...,Position,...,Mean Marker Error
    Frame,Time (Seconds),X,Y,Z,X,Y,Z,W,X,Y,Z,
    0,0.000000,12.3,...

Read: every ``Marker`` (its X/Y/Z Position) and every ``Rigid Body`` (Position, and
with "Rotation Type" Quaternion its orientation; Motive writes X, Y, Z, W and the
log holds w, x, y, z). ``Rigid Body Marker`` columns are skipped: they are where the
rigid body expects a marker, filled in while the marker is occluded, not a
measurement. Lengths in the header's "Length Units" (Meters, Centimeters,
Millimeters), converted to metres. An occluded marker is blank cells, read as lost.
Time: frame numbers at the "Export Frame Rate" (the "Time (Seconds)" column when
there is no rate), from the "Capture Start Time" (local time of the capture PC,
taken in this machine's zone) when ``absolute_time``.
"""

from __future__ import annotations

import csv
import os

import numpy as np

from ...model.input_limits import excerpt
from ...model.transforms import quaternion_to_wxyz
from ..logs import RecordingError, TrackerLog
from .formats import (
    TrackerExport,
    check_increasing,
    check_plausible,
    frame_times_ns,
    length_scale,
    local_time_ns,
    unique_names,
)
from .project_csv import open_text
from .text_table import read_rows

START_TIME_FORMATS = (
    "%Y-%m-%d %I.%M.%S.%f %p",
    "%Y-%m-%d %I.%M.%S %p",
    "%Y-%m-%d %H.%M.%S.%f",
    "%Y-%m-%d %H:%M:%S.%f",
)
SKIPPED_TYPES = ("Rigid Body Marker", "RigidBodyMarker", "Bone Marker", "BoneMarker")


def read_motive_csv(path: str | os.PathLike[str], length_unit: str | None = None,
                    absolute_time: bool = True) -> TrackerExport:
    """Read a Motive CSV export as a tracker log (metres, ns, NaN = occluded).

    Args:
        path: the export.
        length_unit: override the header's "Length Units" ("m", "cm", "mm").
        absolute_time: timestamps from the "Capture Start Time" (ns since the epoch) when it is
            there.

    Returns:
        A :class:`TrackerExport` whose notes state the units, time base and skipped columns.

    Raises:
        RecordingError: a file that is not laid out as a Motive export, naming line and column.
    """
    source = str(path)
    notes: list[str] = []
    with open_text(path) as handle:
        meta, rows, axis_line = _header(handle, source)
        axis = rows["Axis"][1]
        body = read_rows(handle, source, axis, axis_line + 1)
    width = len(axis)
    if len(body) == 0:
        raise RecordingError(f"{source}: no data rows after line {axis_line}")
    unit = length_unit
    if unit is None:
        if "Length Units" not in meta:
            raise RecordingError(
                f"{source}: line 1 has no 'Length Units'; pass the unit (--length-unit)"
            )
        unit = meta["Length Units"]
    short, scale = length_scale(unit, source, "line 1: ")
    notes.append(
        f"lengths in {short} ({'given' if length_unit else 'Length Units'}), converted to m"
    )
    columns, markers = _marker_columns(rows, axis, width, source, notes)
    positions = np.stack(
        [body.values[:, [columns[key][f"P{a}"] for a in "XYZ"]] for key in markers], axis=1
    )
    bad = np.isinf(positions)
    if bad.any():
        row = int(np.argwhere(bad)[0][0])
        raise RecordingError(f"{source}: line {body.lines[row]}: infinite coordinate")
    lost = np.isnan(positions).any(axis=2)
    positions[lost] = np.nan
    positions *= scale
    check_plausible(positions, source, short)
    quaternions = _rotations(body, columns, markers, meta, source, notes)
    times, absolute = _times(body, meta, absolute_time, source, notes)
    labels = unique_names([name for name, _ in markers], [marker_id for _, marker_id in markers])
    check_increasing(times, body.lines, source)
    return TrackerExport(
        TrackerLog(times, labels, positions, quaternions), "motive", notes, absolute
    )


def _header(handle, source: str) -> tuple[dict[str, str], dict[str, tuple[int, list[str]]], int]:
    """Line 1's metadata, the header rows by label (``Type``, ``Name``, ``ID``, ``Property``,
    ``Axis``: line number and cells) and the line of the ``Frame,Time (Seconds),...`` row."""
    meta: dict[str, str] = {}
    rows: dict[str, tuple[int, list[str]]] = {}
    number = 0
    axis_line = 0
    for line in iter(handle.readline, ""):
        number += 1
        cells = next(csv.reader([line.rstrip("\r\n")]), [])
        if number == 1 and cells and cells[0].strip() == "Format Version":
            meta = {cells[i].strip(): cells[i + 1].strip() for i in range(0, len(cells) - 1, 2)}
            continue
        if not any(cell.strip() for cell in cells):
            continue
        label = cells[1].strip() if len(cells) > 1 else ""
        if cells[0].strip() == "Frame":
            rows["Axis"] = (number, [cell.strip() for cell in cells])
            axis_line = number
            break
        rows[label or "Property"] = (number, [cell.strip() for cell in cells])
    if not axis_line:
        raise RecordingError(
            f"{source}: no 'Frame,Time (Seconds),X,Y,Z,...' column row: not a Motive CSV "
            f"export (export it with Header information on)"
        )
    for needed in ("Type", "Name"):
        if needed not in rows:
            raise RecordingError(
                f"{source}: no ',{needed},...' header row above line {axis_line} (Motive "
                "writes "
                f"Type, Name, ID and the Position/Rotation row above the Frame row)"
            )
    return meta, rows, axis_line


def _marker_columns(
    rows: dict[str, tuple[int, list[str]]], axis: list[str], width: int, source: str,
    notes: list[str],
) -> tuple[dict[tuple[str, str], dict[str, int]], list[tuple[str, str]]]:
    """Column index of each (marker or rigid body, ID)'s ``PX``.. ``RW``, and the ones with a
    full position, in file order."""
    types, names = (_padded(rows[key][1], width) for key in ("Type", "Name"))
    ids = _padded(rows["ID"][1], width) if "ID" in rows else [""] * width
    properties = _padded(rows.get("Property", (0, []))[1], width)
    columns: dict[tuple[str, str], dict[str, int]] = {}
    order: list[tuple[str, str]] = []
    skipped: set[str] = set()
    for index in range(2, width):
        kind, name, prop, ax = types[index], names[index], properties[index], axis[index].upper()
        if kind in SKIPPED_TYPES:
            skipped.add(kind)
            continue
        if kind not in ("Marker", "Rigid Body") or prop not in ("Position", "Rotation") or not ax:
            continue
        key = (name, ids[index])
        if key not in columns:
            columns[key] = {}
            order.append(key)
        columns[key][f"{prop[0]}{ax}"] = index
    if skipped:
        notes.append(
            f"skipped {', '.join(sorted(skipped))} columns (expected positions, not measurements)"
        )
    markers = [key for key in order if all(f"P{a}" in columns[key] for a in "XYZ")]
    if not markers:
        raise RecordingError(
            f"{source}: line {rows['Type'][0]}: no Marker or Rigid Body with Position X, Y, Z "
            f"columns (types found: {', '.join(sorted(set(types[2:]) - {''})) or 'none'})"
        )
    return columns, markers


def _rotations(body, columns: dict[tuple[str, str], dict[str, int]],
               markers: list[tuple[str, str]], meta: dict[str, str], source: str,
               notes: list[str]) -> np.ndarray | None:
    """Rigid-body rotations as unit quaternions w x y z (Motive writes X, Y, Z, W), NaN where a
    marker has none; None when the export has no quaternion rotations."""
    quaternion_rotation = meta.get("Rotation Type", "Quaternion").strip().lower() == "quaternion"
    with_rotation = [key for key in markers if all(f"R{a}" in columns[key] for a in "XYZW")]
    if not with_rotation:
        return None
    if not quaternion_rotation:
        notes.append(
            f"rigid-body rotations ignored (Rotation Type {meta.get('Rotation Type')}, not "
            "Quaternion)"
        )
        return None
    quaternions = np.full((len(body), len(markers), 4), np.nan)
    for k, key in enumerate(markers):
        if key in with_rotation:
            xyzw = body.values[:, [columns[key][f"R{a}"] for a in "XYZW"]]
            _check_unit_quaternions(xyzw, body.lines, source, key[0])
            quaternions[:, k] = quaternion_to_wxyz(xyzw, "xyzw")
    norm = np.linalg.norm(quaternions, axis=2, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        quaternions = np.where(norm > 0, quaternions / norm, np.nan)
    notes.append("rigid-body rotations read as quaternions (Motive X, Y, Z, W -> w, x, y, z)")
    return quaternions


def _times(body, meta: dict[str, str], absolute_time: bool, source: str,
           notes: list[str]) -> tuple[np.ndarray, bool]:
    """Timestamps (ns): frame numbers at the export rate, else the Time (Seconds) column; from
    the Capture Start Time (local time) when asked and present. Returns them and whether the
    start is absolute."""
    frames = body.values[:, 0]
    rate = _number(meta.get("Export Frame Rate") or meta.get("Capture Frame Rate"))
    start_ns, absolute = 0, False
    if absolute_time and meta.get("Capture Start Time"):
        parsed = local_time_ns(meta["Capture Start Time"], START_TIME_FORMATS)
        if parsed is not None:
            start_ns, absolute = parsed, True
    if rate and np.all(np.isfinite(frames)):
        times = frame_times_ns(frames, rate, 0.0, start_ns, source)
        notes.append(f"time from frame numbers at the Export Frame Rate {rate:g} Hz")
    else:
        seconds = body.values[:, 1]
        if not np.all(np.isfinite(seconds)):
            raise RecordingError(
                f"{source}: no frame rate in line 1 and the Time (Seconds) column has gaps"
            )
        times = frame_times_ns(seconds, 1.0, 0.0, start_ns, source)  # seconds x 1e9
        notes.append("time from the Time (Seconds) column")
    notes.append(
        f"absolute start: Capture Start Time {meta['Capture Start Time']} (local time, this "
        "machine's zone)"
        if absolute
        else "no absolute start used: times are from the take's start"
    )
    return times, absolute

QUATERNION_NORM_TOLERANCE = 0.01
"""Motive writes unit quaternions to about 6 digits; a norm further than this from 1 is damage."""


def _check_unit_quaternions(xyzw: np.ndarray, lines: np.ndarray, source: str, name: str) -> None:
    """Refuse a rotation that is not a unit quaternion (an empty row, a lost body, is allowed).

    ``1e308`` became a zero-norm quaternion and ``inf`` NaN, both with exit 0.

    Args:
        xyzw: (N, 4) the Rotation X, Y, Z, W columns.
        lines: (N,) file line of each row.
        source: the file, for the message.
        name: the rigid body's name, for the message.

    Raises:
        RecordingError: naming the line and the body.
    """
    lost = np.isnan(xyzw).any(axis=1)
    with np.errstate(over="ignore", invalid="ignore"):
        norm = np.linalg.norm(xyzw, axis=1)  # 1e308 overflows to inf: refused too
    bad = ~lost & ~(np.abs(norm - 1.0) <= QUATERNION_NORM_TOLERANCE)
    if bad.any():
        row = int(np.argmax(bad))
        raise RecordingError(
            f"{source}: line {int(lines[row])}: rotation of {excerpt(name)} has norm "
            f"{float(norm[row]):.6g}, not a unit quaternion (X, Y, Z, W)"
        )


def _padded(cells: list[str], width: int) -> list[str]:
    return (cells + [""] * width)[:width]


def _number(text: str | None) -> float | None:
    try:
        value = float(text) if text else None
    except ValueError:
        return None
    return value if value is not None and value > 0 else None

