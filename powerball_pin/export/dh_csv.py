"""DH table as CSV: written from a model (or a :class:`DHTable`) and read back.

``#`` comment lines carry the metadata (model name, convention, units, base transform, fixed
frames, payload as ``# payload: mass_kg=M com_m=X Y Z``), then one header row whose column names
carry the unit (``theta_offset_rad``, ``d_m``, ``velocity_rad_per_s``, ``compliance_rad_per_Nm``,
``mass_kg``, ``com_x_m``, ``effort_Nm``; ``_deg``, ``_mm``, ``_deg_per_s`` ... are accepted on
read and converted to SI), then one row per joint. Numbers are written with ``repr`` so a written
table reads back bit for bit. The table itself and its checks are in ``dh_table.py``.
"""

from __future__ import annotations

import csv
import io
import re
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic_output import write_text_atomic
from ..model.robot_model import FixedFrame, RobotModel
from .dh_table import (
    COLUMN_KIND,
    CONVENTION,
    FORMAT_NAME,
    FORMAT_VERSION,
    PARAMETERS,
    SI_UNITS,
    UNIT_SCALE,
    DHTable,
    DHTableError,
    assemble_model,
    dh_table_from_model,
    model_from_dh_table,
    parse_float,
    parse_matrix,
    parse_payload,
    text_and_source,
)
from .text_safety import one_line

_COLUMN_UNIT = {
    "rad": "rad",
    "deg": "deg",
    "m": "m",
    "mm": "mm",
    "cm": "cm",
    "rad_per_s": "rad/s",
    "deg_per_s": "deg/s",
    "rad_per_Nm": "rad/Nm",
    "urad_per_Nm": "urad/Nm",
    "kg": "kg",
    "g": "g",
    "Nm": "Nm",
}


def _num(value: float) -> str:
    return repr(float(value))


def _column_names(has_beta: bool, has_limits: bool, has_compliance: bool = False,
                  has_inertial: bool = False, has_harmonics: bool = False,
                  has_effort: bool = False) -> list[str]:
    columns = ["joint", "theta_offset_rad", "d_m", "a_m", "alpha_rad"]
    if has_beta:
        columns.append("beta_rad")
    if has_limits:
        columns += ["lower_rad", "upper_rad", "velocity_rad_per_s"]
    if has_compliance:
        columns.append("compliance_rad_per_Nm")
    if has_inertial:
        columns += ["mass_kg", "com_x_m", "com_y_m", "com_z_m"]
    if has_harmonics:
        columns += ["harmonic_sin_rad", "harmonic_cos_rad"]
    if has_effort:
        columns.append("effort_Nm")
    return columns


def dh_csv_text(model: RobotModel | DHTable) -> str:
    """CSV text of the DH table (SI units, full double precision; the format in the module
    docstring).

    Args:
        model: the robot, or a :class:`DHTable` already made from one.

    Returns:
        The CSV text, comment lines first.
    """
    dh = model if isinstance(model, DHTable) else dh_table_from_model(model)
    lines = [
        f"# {FORMAT_NAME} version {FORMAT_VERSION}",
        f"# model: {one_line(dh.model_name)}",
        f"# convention: {CONVENTION}",
        "# units: theta_offset, alpha, beta, lower, upper, harmonic_sin, harmonic_cos in rad; "
        "d, a in m; velocity in rad/s; effort in Nm (column names carry the unit)",
    ]
    if dh.transform_base_to_world is not None:
        lines.append("# transform_base_to_world (row-major 4x4, m): "
                     + " ".join(_num(v) for v in np.ravel(dh.transform_base_to_world)))
    for frame in dh.frames or ():
        lines.append(f"# frame: {frame.name} parent={frame.parent} transform_frame_to_parent="
                     + " ".join(_num(v) for v in np.ravel(frame.transform_frame_to_parent)))
    if dh.payload is not None:
        lines.append(
            f"# payload: mass_kg={_num(dh.payload.mass)} com_m="
            + " ".join(_num(v) for v in dh.payload.com)
        )
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(
        _column_names(
            dh.beta is not None,
            dh.limits is not None,
            dh.compliance is not None,
            dh.inertial is not None,
            dh.harmonics is not None,
            dh.effort is not None,
        )
    )
    for i, name in enumerate(dh.joint_names):
        row = [name, *(_num(v) for v in dh.table[i])]
        if dh.beta is not None:
            row.append(_num(dh.beta[i]))
        if dh.limits is not None:
            row += [_num(v) for v in dh.limits[i]]
        if dh.compliance is not None:
            row.append(_num(dh.compliance[i]))
        if dh.inertial is not None:
            row += [_num(v) for v in dh.inertial[i]]
        if dh.harmonics is not None:
            row += [_num(v) for v in dh.harmonics[i]]
        if dh.effort is not None:
            row.append(_num(dh.effort[i]))
        writer.writerow(row)
    return "\n".join(lines) + "\n" + buffer.getvalue()



def write_dh_csv(model: RobotModel, path: str | Path) -> Path:
    """Write :func:`dh_csv_text` of ``model`` to ``path`` atomically (temporary name, then rename).

    Args:
        model: the robot.
        path: the file to write (replaced if it exists).

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        OSError: the file cannot be written.
    """
    path = Path(path)
    write_text_atomic(path, dh_csv_text(model))
    return path



def _parse_column(name: str, source: str) -> tuple[str, float]:
    """``d_mm`` -> ("d", 1e-3); the unit suffix is required."""
    name = name.strip()
    if name in COLUMN_KIND:
        unit = SI_UNITS[COLUMN_KIND[name]].replace("/", "_per_")
        raise DHTableError(
            source, f"column {name!r}", f"has no unit; name it {name}_{unit} (or another unit)"
        )
    for parameter in sorted(COLUMN_KIND, key=len, reverse=True):
        if name.startswith(parameter + "_"):
            suffix = name[len(parameter) + 1:]
            kind = COLUMN_KIND[parameter]
            column_unit = _COLUMN_UNIT.get(suffix)
            if column_unit is None or column_unit not in UNIT_SCALE[kind]:
                allowed = ", ".join(
                    f"{parameter}_{u.replace('/', '_per_')}" for u in UNIT_SCALE[kind]
                )
                raise DHTableError(
                    source, f"column {name!r}", f"unknown unit {suffix!r} (use {allowed})"
                )
            return parameter, UNIT_SCALE[kind][column_unit]
    raise DHTableError(source, f"column {name!r}", "unknown column (expected joint, " +
                       ", ".join(f"{p}_<unit>" for p in PARAMETERS) + ")")



def read_dh_csv(
    path: str | Path | None = None, *, text: str | None = None, source: str | None = None
) -> DHTable:
    """Parse a DH CSV from a file or from its contents; give exactly one of them.

    Args:
        path: the file to read (or None with ``text``).
        text: the file's contents instead of a path.
        source: the name error messages give the input (default: the path, or ``<csv>``).

    Returns:
        The table in SI units (column units converted), the file's metadata.

    Raises:
        TypeError: both or neither of ``path`` and ``text``.
        DHTableError: unreadable file or bad content (the message names line and column).
    """
    text, source = text_and_source(path, text, source, "<csv>")
    comments: list[tuple[int, str]] = []
    data_lines: list[tuple[int, str]] = []
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped:
            continue
        (comments if stripped.startswith("#") else data_lines).append((number, stripped))
    if not data_lines:
        raise DHTableError(source, "file", "has no header row and no joint rows")
    model_name, base, frames, payload = "dh_model", None, None, None
    metadata: dict[str, Any] = {}
    for number, line in comments:
        body = line.lstrip("#").strip()
        key, _, value = body.partition(":")
        key, value = key.strip(), value.strip()
        where = f"line {number}"
        if key == "model":
            model_name = value or model_name
        elif key.startswith("transform_base_to_world"):
            base = parse_matrix(value.split(), source, f"{where} (transform_base_to_world)")
        elif key == "frame":
            match = re.fullmatch(r"(\S+)\s+parent=(\S+)\s+transform_frame_to_parent=(.*)", value)
            if match is None:
                raise DHTableError(
                    source,
                    where,
                    "expected 'frame: NAME parent=PARENT transform_frame_to_parent=16 numbers'",
                )
            frames = frames or []
            frames.append(
                FixedFrame(
                    match[1],
                    match[2],
                    parse_matrix(match[3].split(), source, f"{where} (frame {match[1]})"),
                )
            )
        elif key == "payload":
            match = re.fullmatch(r"mass_kg=(\S+)\s+com_m=(.*)", value)
            if match is None:
                raise DHTableError(source, where, "expected 'payload: mass_kg=M com_m=X Y Z'")
            payload = parse_payload(match[1], match[2].split(), source, where)
        elif key:
            metadata[key] = value
    rows = list(csv.reader([line for _, line in data_lines]))
    header, body_rows = rows[0], rows[1:]
    if not header or header[0].strip() != "joint":
        raise DHTableError(
            source, f"line {data_lines[0][0]}", "the header row must start with the column 'joint'"
        )
    columns = [_parse_column(name, source) for name in header[1:]]
    seen = [parameter for parameter, _ in columns]
    for parameter in set(seen):
        if seen.count(parameter) > 1:
            raise DHTableError(source, "header", f"{parameter} appears in more than one column")
    if not body_rows:
        raise DHTableError(source, "file", "has a header but no joint rows")
    names: list[str] = []
    values: dict[str, list[float]] = {parameter: [] for parameter in seen}
    for index, row in enumerate(body_rows):
        line_number = data_lines[index + 1][0]
        if len(row) != len(header):
            raise DHTableError(
                source, f"line {line_number}", f"expected {len(header)} columns, got {len(row)}"
            )
        names.append(row[0].strip())
        for (parameter, scale), cell, column in zip(columns, row[1:], header[1:], strict=True):
            values[parameter].append(
                parse_float(cell, source, f"line {line_number}, column {column.strip()}") * scale
            )
    return assemble_model(source, model_name, names, values, base, frames, metadata, payload)



def model_from_dh_csv(path: str | Path | None = None, template: RobotModel | None = None, *,
                      text: str | None = None) -> RobotModel:
    """Read a DH CSV back to a model (see :func:`~.dh_table.model_from_dh_table`).

    Args:
        path: the file to read (or None with ``text``).
        template: the model that supplies what the table lacks (limits, base, frames, physics).
        text: the file's contents instead of a path.

    Returns:
        The model.

    Raises:
        TypeError: both or neither of ``path`` and ``text``.
        DHTableError: bad content, or no limits and no template.
    """
    return model_from_dh_table(read_dh_csv(path, text=text), template)
