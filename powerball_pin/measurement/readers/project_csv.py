"""The project's own joint and tracker logs (CSV, SI units, integer nanoseconds), with validating
readers.

Joint log (``joints.csv``)::

    # optional comment lines
    timestamp_ns,q1,q2,q3,q4,q5,q6[,dq1,dq2,dq3,dq4,dq5,dq6]

Tracker log (``tracker.csv``), per marker ``<m>`` three (optionally seven) columns::

    timestamp_ns,<m>_x,<m>_y,<m>_z[,<m>_qw,<m>_qx,<m>_qy,<m>_qz],...

Timestamps are integer nanoseconds (strictly increasing); angles radians, rates
rad/s, lengths metres, quaternions (w, x, y, z). In a tracker log an empty cell
or ``nan`` means the tracker lost that marker in that frame. Columns are matched
by name (order is free, but missing, extra or duplicate columns are errors).

Readers raise :class:`RecordingError` naming file, line and column. Values that
look like degrees (|q| > 2 pi + 0.5) or millimetres (|x| > 10 m) when radians or
metres are declared are errors; pass ``angle_unit="deg"`` or ``length_unit="mm"``
to convert at the edge. The body is parsed in blocks (:mod:`.text_table`), so
memory stays at the values kept plus one block of text.
"""

from __future__ import annotations

import csv
import itertools
import os
from typing import TextIO, cast

import numpy as np
from numpy.typing import NDArray

from ...input_files import TABLE_BYTES, open_input
from ..logs import (
    ANGLE_UNITS,
    JOINT_COLUMNS,
    LENGTH_UNITS,
    MAX_PLAUSIBLE_ANGLE_RAD,
    MAX_PLAUSIBLE_DISTANCE_M,
    MAX_PLAUSIBLE_JOINT_RATE,
    POSITION_SUFFIXES,
    QUATERNION_NORM_TOLERANCE,
    QUATERNION_SUFFIXES,
    TIMESTAMP_COLUMN,
    VELOCITY_COLUMNS,
    JointLog,
    RecordingError,
    TrackerLog,
)
from .text_table import NumericRows, read_rows

TIMESTAMP_HINT = " (timestamps are integer nanoseconds, not seconds or floats)"


def unit_scale(units: dict[str, float], unit: str, what: str) -> float:
    """The factor to SI of a unit.

    Args:
        units: unit name -> factor.
        unit: the unit asked for.
        what: "angle" or "length", for messages.

    Returns:
        The factor.

    Raises:
        RecordingError: an unknown unit, naming the choices.
    """
    if unit not in units:
        raise RecordingError(f"unknown {what} unit {unit!r}; use one of {', '.join(units)}")
    return units[unit]


def open_text(path: str | os.PathLike[str]) -> TextIO:
    """Open a text export (UTF-8, a byte-order mark skipped, newlines as written) through the one
    bounded opener (:func:`powerball_pin.input_files.open_input`).

    Regular files only; at most :data:`~powerball_pin.input_files.TABLE_BYTES` and lines of at most
    :data:`~powerball_pin.input_files.LINE_BYTES`, counted while reading; a byte that is not UTF-8
    is one line naming the file.

    Args:
        path: the file.

    Returns:
        The open text handle.

    Raises:
        RecordingError: missing, unreadable, not a regular file, and while reading: over a
            budget, a NUL byte or not UTF-8 (the error names the file).
    """
    return cast(TextIO, open_input(path, TABLE_BYTES, text=True, error=_recording_error))


def _recording_error(path: str, problem: str) -> RecordingError:
    return RecordingError(f"{path}: {problem}")


class _Csv:
    """Header and parsed body of one project CSV file."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = path
        self.source = str(path)
        try:
            with open_text(path) as handle:
                self.header, self.header_line = self._header(handle)
                index = self.column_index()
                stamp = index.get(TIMESTAMP_COLUMN)
                self.rows: NumericRows = read_rows(
                    handle,
                    self.source,
                    self.header,
                    self.header_line + 1,
                    ",",
                    stamp,
                    TIMESTAMP_HINT,
                )
        except UnicodeDecodeError as error:
            raise RecordingError(f"{self.source}: not a text (UTF-8) CSV file: {error}") from None
        if not len(self.rows):
            raise RecordingError(
                f"{self.source}: no data rows after the header (line {self.header_line})"
            )

    def _header(self, handle: TextIO) -> tuple[list[str], int]:
        seen_text = False
        for number, line in enumerate(iter(handle.readline, ""), start=1):
            stripped = line.strip()
            if not stripped:
                continue
            seen_text = True
            if stripped.startswith("#"):
                continue
            return [cell.strip() for cell in next(csv.reader([stripped]))], number
        if not seen_text:
            raise RecordingError(f"{self.source}: empty file (expected a CSV header and data rows)")
        raise RecordingError(f"{self.source}: no header line (only comments)")

    def column_index(self) -> dict[str, int]:
        index: dict[str, int] = {}
        for position, name in enumerate(self.header):
            if name in index:
                raise RecordingError(
                    f"{self.source}: line {self.header_line}: column {name!r} appears twice"
                )
            index[name] = position
        return index

    def where(self, row: int, column: str | None = None) -> str:
        text = f"{self.source}: line {int(self.rows.lines[row])}"
        return f"{text}, column {column!r}" if column is not None else text

    def cell(self, row: int, column: int) -> str:
        """The text of one cell, re-read from the file (error messages only)."""
        line = int(self.rows.lines[row])
        with open_text(self.path) as handle:
            text = next(itertools.islice(handle, line - 1, None), "")
        cells = next(csv.reader([text.strip()]), [])
        return cells[column].strip() if column < len(cells) else ""

    def timestamps(self) -> NDArray[np.int64]:
        timestamps = self.rows.integers
        assert timestamps is not None
        steps = np.diff(timestamps)
        if np.any(steps <= 0):
            row = int(np.argmax(steps <= 0)) + 1
            kind = "repeats the previous timestamp" if steps[row - 1] == 0 else "goes backwards"
            raise RecordingError(
                f"{self.where(row, TIMESTAMP_COLUMN)}: timestamp {timestamps[row]} {kind} "
                f"({timestamps[row - 1]} on line {self.rows.lines[row - 1]}); timestamps must "
                f"strictly increase"
            )
        return timestamps

    def floats(self, column: int, allow_missing: bool) -> NDArray[np.float64]:
        values = self.rows.values[:, column]
        bad = np.isinf(values) if allow_missing else ~np.isfinite(values)
        if np.any(bad):
            row = int(np.argmax(bad))
            name, cell = self.header[column], self.cell(row, column)
            if np.isinf(values[row]):
                raise RecordingError(f"{self.where(row, name)}: infinite value {cell[:40]!r}")
            problem = "is empty" if not cell else "NaN is not allowed in a joint log"
            raise RecordingError(f"{self.where(row, name)}: {problem}")
        return values

    def check_columns(self, expected: list[str], kind: str) -> dict[str, int]:
        index = self.column_index()
        missing = [name for name in expected if name not in index]
        if missing:
            raise RecordingError(
                f"{self.source}: line {self.header_line}: {kind} is missing column(s) "
                f"{', '.join(missing)} (header: {','.join(self.header)[:200]})"
            )
        extra = [name for name in self.header if name not in expected]
        if extra:
            raise RecordingError(
                f"{self.source}: line {self.header_line}: unexpected column(s) "
                f"{', '.join(extra)[:200]} "
                f"in a {kind} (expected {','.join(expected)})"
            )
        return index


def _first_over(values: NDArray[np.float64], limit: float) -> tuple[int, int] | None:
    over = np.abs(values) > limit
    if not np.any(over):
        return None
    row, column = np.argwhere(over)[0]
    return int(row), int(column)


def read_joint_log(path: str | os.PathLike[str], angle_unit: str = "rad") -> JointLog:
    """Read a joint log CSV.

    Args:
        path: the file.
        angle_unit: "rad" or "deg", the unit of q in the file (and of dq per second).

    Returns:
        A :class:`JointLog` in radians and rad/s.

    Raises:
        RecordingError: malformed content, naming file, line and column.
    """
    scale = unit_scale(ANGLE_UNITS, angle_unit, "angle")
    table = _Csv(path)
    index = table.column_index()
    has_velocities = any(name in index for name in VELOCITY_COLUMNS)
    expected = [TIMESTAMP_COLUMN, *JOINT_COLUMNS, *(VELOCITY_COLUMNS if has_velocities else ())]
    index = table.check_columns(expected, "joint log")
    timestamps = table.timestamps()
    hint = (
        " (pass angle_unit='deg', on the command line --angle-unit deg)"
        if angle_unit == "rad"
        else ""
    )
    q = np.column_stack([table.floats(index[name], False) for name in JOINT_COLUMNS])
    q *= scale  # in place: no second copy of a large log
    where = _first_over(q, MAX_PLAUSIBLE_ANGLE_RAD)
    if where is not None:
        row, joint = where
        raise RecordingError(
            f"{table.where(row, JOINT_COLUMNS[joint])}: {q[row, joint] / scale:g} {angle_unit} "
            f"is beyond 2 pi + 0.5 rad; this looks like degrees{hint}"
        )
    dq = None
    if has_velocities:
        dq = np.column_stack([table.floats(index[name], False) for name in VELOCITY_COLUMNS])
        dq *= scale
        where = _first_over(dq, MAX_PLAUSIBLE_JOINT_RATE)
        if where is not None:
            row, joint = where
            raise RecordingError(
                f"{table.where(row, VELOCITY_COLUMNS[joint])}: {dq[row, joint] / scale:g} "
                f"{angle_unit}/s is beyond {MAX_PLAUSIBLE_JOINT_RATE:g} rad/s; "
                f"this looks like deg/s{hint}"
            )
    return JointLog(timestamps, q, dq)


def _marker_columns(
    source: str, header: list[str], header_line: int
) -> tuple[list[str], dict[str, dict[str, int]]]:
    if TIMESTAMP_COLUMN not in header:
        raise RecordingError(
            f"{source}: line {header_line}: tracker log is missing column {TIMESTAMP_COLUMN!r}"
        )
    names: list[str] = []
    columns: dict[str, dict[str, int]] = {}
    for position, column in enumerate(header):
        if column == TIMESTAMP_COLUMN:
            continue
        marker, _, suffix = column.rpartition("_")
        if not marker or suffix not in POSITION_SUFFIXES + QUATERNION_SUFFIXES:
            raise RecordingError(
                f"{source}: line {header_line}: unexpected column {column[:60]!r} in a "
                f"tracker log (expected <marker>_x/_y/_z and optionally _qw/_qx/_qy/_qz)"
            )
        if marker not in columns:
            names.append(marker)
            columns[marker] = {}
        columns[marker][suffix] = position
    if not names:
        raise RecordingError(f"{source}: line {header_line}: tracker log has no marker columns")
    for marker in names:
        present = columns[marker]
        missing = [f"{marker}_{s}" for s in POSITION_SUFFIXES if s not in present]
        if missing:
            raise RecordingError(f"{source}: line {header_line}: tracker log is missing column(s) "
                                 f"{', '.join(missing)}")
        quaternion = [s for s in QUATERNION_SUFFIXES if s in present]
        if quaternion and len(quaternion) != 4:
            missing = [f"{marker}_{s}" for s in QUATERNION_SUFFIXES if s not in present]
            raise RecordingError(f"{source}: line {header_line}: marker {marker!r} has a partial "
                                 f"quaternion, missing column(s) {', '.join(missing)}")
    return names, columns


def read_tracker_log(path: str | os.PathLike[str], length_unit: str = "m") -> TrackerLog:
    """Read a tracker log CSV.

    Args:
        path: the file.
        length_unit: "m", "cm" or "mm", the unit of x y z in the file.

    Returns:
        A :class:`TrackerLog` in metres; lost markers (empty or NaN cells) are NaN. A marker must be
        wholly present or wholly lost in a row (partial coordinates are an error).

    Raises:
        RecordingError: malformed content, naming file, line and column.
    """
    scale = unit_scale(LENGTH_UNITS, length_unit, "length")
    table = _Csv(path)
    table.column_index()
    names, columns = _marker_columns(table.source, table.header, table.header_line)
    timestamps = table.timestamps()
    count = len(table.rows)
    positions = np.empty((count, len(names), 3))
    with_quaternions = any("qw" in columns[name] for name in names)
    quaternions = np.full((count, len(names), 4), np.nan) if with_quaternions else None
    hint = (
        " (pass length_unit='mm', on the command line --length-unit mm)"
        if length_unit == "m"
        else ""
    )
    for k, marker in enumerate(names):
        for axis, suffix in enumerate(POSITION_SUFFIXES):
            positions[:, k, axis] = table.floats(columns[marker][suffix], True)
        lost = np.isnan(positions[:, k])
        partial = np.any(lost, axis=1) & ~np.all(lost, axis=1)
        if np.any(partial):
            row = int(np.argmax(partial))
            raise RecordingError(f"{table.where(row)}: marker {marker!r} has only some of x, y, z; "
                                 f"a lost marker must have all three empty or NaN")
        positions[:, k] *= scale
        where = _first_over(positions[:, k], MAX_PLAUSIBLE_DISTANCE_M)
        if where is not None:
            row, axis = where
            raise RecordingError(
                f"{table.where(row, f'{marker}_{POSITION_SUFFIXES[axis]}')}: "
                f"{positions[row, k, axis] / scale:g} {length_unit} is beyond "
                f"{MAX_PLAUSIBLE_DISTANCE_M:g} m from the camera; this looks like millimetres{hint}"
            )
        if quaternions is not None and "qw" in columns[marker]:
            for axis, suffix in enumerate(QUATERNION_SUFFIXES):
                quaternions[:, k, axis] = table.floats(columns[marker][suffix], True)
            norm = np.linalg.norm(quaternions[:, k], axis=1)
            bad = np.isfinite(norm) & (np.abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE)
            if np.any(bad):
                row = int(np.argmax(bad))
                raise RecordingError(
                    f"{table.where(row)}: quaternion of marker {marker!r} has norm "
                    f"{norm[row]:.6g}, not 1"
                )
            quaternions[:, k] /= norm[:, None]
    del table
    return TrackerLog(timestamps, names, positions, quaternions)


def is_project_tracker_csv(header: list[str]) -> bool:
    """True when a CSV header is the project's tracker log.

    Args:
        header: the header cells.

    Returns:
        True with ``timestamp_ns`` and at least one ``<m>_x`` column.
    """
    return TIMESTAMP_COLUMN in header and any(cell.endswith("_x") for cell in header)
