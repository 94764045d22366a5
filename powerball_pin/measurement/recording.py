"""Recording formats: joint logs and tracker logs as CSV, with validating readers.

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
to convert at the edge. A last line without its newline is a row cut off by a
crash (the writers end every row with a newline): it is dropped with a
:class:`TruncatedRowWarning`, never parsed, since a cut number can still look valid.
"""

from __future__ import annotations

import csv
import io
import math
import os
import time
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import MeasurementError

JOINT_COUNT = 6
JOINT_COLUMNS: tuple[str, ...] = tuple(f"q{i}" for i in range(1, JOINT_COUNT + 1))
VELOCITY_COLUMNS: tuple[str, ...] = tuple(f"dq{i}" for i in range(1, JOINT_COUNT + 1))
TIMESTAMP_COLUMN = "timestamp_ns"
POSITION_SUFFIXES: tuple[str, ...] = ("x", "y", "z")
QUATERNION_SUFFIXES: tuple[str, ...] = ("qw", "qx", "qy", "qz")

MAX_PLAUSIBLE_ANGLE_RAD = 2.0 * math.pi + 0.5
"""Above this a joint angle declared in radians is taken to be in degrees."""
MAX_PLAUSIBLE_JOINT_RATE = 20.0
"""rad/s; above this a joint velocity declared in rad/s is taken to be in deg/s."""
MAX_PLAUSIBLE_DISTANCE_M = 10.0
"""Above this a tracker coordinate declared in metres is taken to be in millimetres."""
QUATERNION_NORM_TOLERANCE = 1e-2

ANGLE_UNITS: dict[str, float] = {"rad": 1.0, "deg": math.pi / 180.0}
LENGTH_UNITS: dict[str, float] = {"m": 1.0, "cm": 1e-2, "mm": 1e-3}


class RecordingError(MeasurementError):
    """A recording that cannot be read as declared; the message names file, line and column."""


class TruncatedRowWarning(UserWarning):
    """The last line of a recording was cut off (no newline) and was dropped."""


# --------------------------------------------------------------------------------------
# In-memory logs
# --------------------------------------------------------------------------------------
def _check_timestamps(timestamps_ns: NDArray[np.int64], what: str) -> None:
    if timestamps_ns.ndim != 1:
        raise RecordingError(f"{what} timestamps must be one-dimensional, got shape {timestamps_ns.shape}")
    steps = np.diff(timestamps_ns)
    if np.any(steps <= 0):
        index = int(np.argmax(steps <= 0)) + 1
        kind = "repeats" if steps[index - 1] == 0 else "goes backwards"
        raise RecordingError(f"{what} timestamp {index} ({timestamps_ns[index]} ns) {kind} "
                         f"after {timestamps_ns[index - 1]} ns; timestamps must strictly increase")


@dataclass(frozen=True)
class JointLog:
    """Joint feedback: ``timestamps_ns`` int64 (N,), ``q`` (N, 6) rad, ``dq`` (N, 6) rad/s or None."""

    timestamps_ns: NDArray[np.int64]
    q: NDArray[np.float64]
    dq: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "timestamps_ns", np.asarray(self.timestamps_ns, dtype=np.int64))
        object.__setattr__(self, "q", np.asarray(self.q, dtype=float))
        count = self.timestamps_ns.shape[0] if self.timestamps_ns.ndim == 1 else -1
        if self.q.shape != (count, JOINT_COUNT):
            raise RecordingError(f"joint log q must have shape (N, {JOINT_COUNT}) matching {count} timestamps, "
                             f"got {self.q.shape}")
        if not np.all(np.isfinite(self.q)):
            raise RecordingError("joint log q contains NaN or infinite angles")
        if self.dq is not None:
            object.__setattr__(self, "dq", np.asarray(self.dq, dtype=float))
            if self.dq.shape != self.q.shape:
                raise RecordingError(f"joint log dq must have shape {self.q.shape}, got {self.dq.shape}")
            if not np.all(np.isfinite(self.dq)):
                raise RecordingError("joint log dq contains NaN or infinite velocities")
        _check_timestamps(self.timestamps_ns, "joint log")

    def __len__(self) -> int:
        return int(self.timestamps_ns.shape[0])

    @property
    def duration_s(self) -> float:
        return float(self.timestamps_ns[-1] - self.timestamps_ns[0]) * 1e-9 if len(self) else 0.0


@dataclass(frozen=True)
class TrackerLog:
    """Tracker frames: ``timestamps_ns`` (M,), ``positions`` (M, K, 3) m in the camera frame, NaN = lost.

    ``quaternions`` (M, K, 4) (w, x, y, z), orientation of each marker body in the camera frame, or None.
    """

    timestamps_ns: NDArray[np.int64]
    marker_names: list[str]
    positions: NDArray[np.float64]
    quaternions: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "timestamps_ns", np.asarray(self.timestamps_ns, dtype=np.int64))
        object.__setattr__(self, "marker_names", [str(name) for name in self.marker_names])
        object.__setattr__(self, "positions", np.asarray(self.positions, dtype=float))
        count = self.timestamps_ns.shape[0] if self.timestamps_ns.ndim == 1 else -1
        markers = len(self.marker_names)
        if markers == 0:
            raise RecordingError("tracker log needs at least one marker")
        if len(set(self.marker_names)) != markers:
            raise RecordingError(f"tracker log marker names repeat: {self.marker_names}")
        if self.positions.shape != (count, markers, 3):
            raise RecordingError(f"tracker positions must have shape ({count}, {markers}, 3), got {self.positions.shape}")
        if np.any(np.isinf(self.positions)):
            raise RecordingError("tracker positions contain infinite values (use NaN for a lost marker)")
        if self.quaternions is not None:
            object.__setattr__(self, "quaternions", np.asarray(self.quaternions, dtype=float))
            if self.quaternions.shape != (count, markers, 4):
                raise RecordingError(f"tracker quaternions must have shape ({count}, {markers}, 4), "
                                 f"got {self.quaternions.shape}")
        _check_timestamps(self.timestamps_ns, "tracker log")

    def __len__(self) -> int:
        return int(self.timestamps_ns.shape[0])

    @property
    def visible(self) -> NDArray[np.bool_]:
        """(M, K): True where the marker was seen (all three coordinates finite)."""
        return np.all(np.isfinite(self.positions), axis=-1)

    @property
    def duration_s(self) -> float:
        return float(self.timestamps_ns[-1] - self.timestamps_ns[0]) * 1e-9 if len(self) else 0.0


# --------------------------------------------------------------------------------------
# CSV reading
# --------------------------------------------------------------------------------------
def _fill_empty_cells(text: str) -> str:
    """Write ``nan`` into the empty cells of comma-separated lines (no quoting)."""
    text = "\n" + text + "\n"
    for _ in range(2):
        text = text.replace(",,", ",nan,")
    return text.replace("\n,", "\nnan,").replace(",\n", ",nan\n").strip("\n")


@dataclass
class _Table:
    """Header and raw data lines of a CSV file; parsed fast in C, cell by cell only to explain an error."""

    source: str
    header: list[str]
    header_line: int
    data_lines: list[str]
    lines: list[int]
    _rows: list[list[str]] | None = None
    _fast: tuple[NDArray[np.int64], NDArray[np.float64]] | None = None
    _fast_tried: bool = False

    def column_index(self) -> dict[str, int]:
        index: dict[str, int] = {}
        for position, name in enumerate(self.header):
            if name in index:
                raise RecordingError(f"{self.source}: line {self.header_line}: column {name!r} appears twice")
            index[name] = position
        return index

    def where(self, row: int, column: str | None = None) -> str:
        text = f"{self.source}: line {self.lines[row]}"
        return f"{text}, column {column!r}" if column is not None else text

    @property
    def rows(self) -> list[list[str]]:
        if self._rows is None:
            self._rows = [[cell.strip() for cell in cells] for cells in csv.reader(self.data_lines)]
        return self._rows

    def fast(self, timestamp_column: int) -> tuple[NDArray[np.int64], NDArray[np.float64]] | None:
        """(timestamps, all columns as float with empty cells NaN) parsed by numpy, or None if that fails."""
        if not self._fast_tried:
            self._fast_tried = True
            text = "\n".join(self.data_lines)
            if '"' not in text:
                others = [i for i in range(len(self.header)) if i != timestamp_column]
                dtype = np.dtype([("t", np.int64), ("v", float, (len(others),))])
                try:
                    parsed = np.loadtxt(io.StringIO(_fill_empty_cells(text)), delimiter=",", dtype=dtype,
                                        usecols=[timestamp_column, *others], ndmin=1)
                except ValueError:
                    pass
                else:
                    matrix = np.empty((len(self.data_lines), len(self.header)))
                    matrix[:, others] = parsed["v"].reshape(len(self.data_lines), len(others))
                    matrix[:, timestamp_column] = np.nan
                    self._fast = (np.ascontiguousarray(parsed["t"]), matrix)
        return self._fast


def _read_table(path: str | os.PathLike[str]) -> _Table:
    source = str(path)
    try:
        with open(path, newline="") as handle:
            text = handle.read()
    except UnicodeDecodeError as error:
        raise RecordingError(f"{source}: not a text (UTF-8) CSV file: {error}") from None
    if not text.strip():
        raise RecordingError(f"{source}: empty file (expected a CSV header and data rows)")
    lines = text.splitlines(keepends=True)
    truncated = not lines[-1].endswith(("\n", "\r"))
    header: list[str] | None = None
    header_line = 0
    data_lines: list[str] = []
    line_numbers: list[int] = []
    for number, line in enumerate(lines, start=1):
        stripped = line.strip()
        if not stripped:
            continue
        if header is None:
            if stripped.startswith("#"):
                continue
            header = [cell.strip() for cell in next(csv.reader([stripped]))]
            header_line = number
            continue
        if number == len(lines) and truncated:
            warnings.warn(f"{source}: line {number} has no end-of-line and was dropped as a row cut off "
                          f"mid-write: {stripped[:60]!r}", TruncatedRowWarning, stacklevel=3)
            continue
        data_lines.append(stripped)
        line_numbers.append(number)
    if header is None:
        raise RecordingError(f"{source}: no header line (only comments)")
    table = _Table(source, header, header_line, data_lines, line_numbers)
    if not data_lines:
        raise RecordingError(f"{source}: no data rows after the header (line {header_line})")
    quoted = any('"' in line for line in data_lines)
    counts = [len(cells) for cells in table.rows] if quoted else [line.count(",") + 1 for line in data_lines]
    for row, count in enumerate(counts):
        if count != len(header):
            raise RecordingError(f"{table.where(row)}: has {count} cells, the header has {len(header)}")
    return table


def _timestamps(table: _Table, column: int) -> NDArray[np.int64]:
    fast = table.fast(column)
    if fast is not None:
        timestamps = fast[0]
    else:
        cells = [row[column] for row in table.rows]
        try:
            timestamps = np.array(cells, dtype=np.int64)
        except (ValueError, OverflowError):
            for row, cell in enumerate(cells):
                try:
                    int(cell)
                except ValueError:
                    hint = ""
                    try:
                        float(cell)
                        hint = " (timestamps are integer nanoseconds, not seconds or floats)"
                    except ValueError:
                        pass
                    raise RecordingError(f"{table.where(row, TIMESTAMP_COLUMN)}: {cell!r} is not an integer"
                                         f"{hint}") from None
            raise RecordingError(f"{table.source}: column {TIMESTAMP_COLUMN!r}: timestamp out of range") from None
    steps = np.diff(timestamps)
    if np.any(steps <= 0):
        row = int(np.argmax(steps <= 0)) + 1
        kind = "repeats the previous timestamp" if steps[row - 1] == 0 else "goes backwards"
        raise RecordingError(f"{table.where(row, TIMESTAMP_COLUMN)}: timestamp {timestamps[row]} {kind} "
                             f"({timestamps[row - 1]} on line {table.lines[row - 1]}); timestamps must "
                             f"strictly increase")
    return timestamps


def _floats(table: _Table, column: int, name: str, allow_missing: bool) -> NDArray[np.float64]:
    fast = table.fast(table.column_index()[TIMESTAMP_COLUMN])
    values: NDArray[np.float64] | None = None
    if fast is not None:
        values = fast[1][:, column]
    else:
        try:
            values = np.array([row[column] or "nan" for row in table.rows], dtype=float)
        except ValueError:
            values = None
    if values is None or (not allow_missing and np.any(np.isnan(values))) or np.any(np.isinf(values)):
        for row, cells in enumerate(table.rows):
            cell = cells[column]
            if not cell and allow_missing:
                continue
            try:
                value = float(cell)
            except ValueError:
                problem = "is empty" if not cell else f"{cell!r} is not a number"
                raise RecordingError(f"{table.where(row, name)}: {problem}") from None
            if math.isinf(value):
                raise RecordingError(f"{table.where(row, name)}: infinite value {cell!r}")
            if math.isnan(value) and not allow_missing:
                raise RecordingError(f"{table.where(row, name)}: NaN is not allowed in a joint log")
        raise RecordingError(f"{table.source}: column {name!r}: unreadable values")  # pragma: no cover
    return values


def _check_columns(table: _Table, expected: list[str], optional: list[str], kind: str) -> dict[str, int]:
    index = table.column_index()
    missing = [name for name in expected if name not in index]
    if missing:
        raise RecordingError(f"{table.source}: line {table.header_line}: {kind} is missing column(s) "
                             f"{', '.join(missing)} (header: {','.join(table.header)})")
    extra = [name for name in table.header if name not in expected and name not in optional]
    if extra:
        raise RecordingError(f"{table.source}: line {table.header_line}: unexpected column(s) {', '.join(extra)} "
                             f"in a {kind} (expected {','.join(expected + optional)})")
    return index


def _unit(units: dict[str, float], unit: str, what: str) -> float:
    if unit not in units:
        raise RecordingError(f"unknown {what} unit {unit!r}; use one of {', '.join(units)}")
    return units[unit]


def _first_over(table: _Table, values: NDArray[np.float64], limit: float) -> tuple[int, int] | None:
    over = np.abs(values) > limit
    if not np.any(over):
        return None
    row, column = np.argwhere(over)[0]
    return int(row), int(column)


def read_joint_log(path: str | os.PathLike[str], angle_unit: str = "rad") -> JointLog:
    """Read a joint log CSV; ``angle_unit`` ("rad" or "deg") is the unit of q (and of dq per second).

    Returns radians and rad/s. Raises :class:`RecordingError` on any malformed content.
    """
    scale = _unit(ANGLE_UNITS, angle_unit, "angle")
    table = _read_table(path)
    index = table.column_index()
    has_velocities = any(name in index for name in VELOCITY_COLUMNS)
    expected = [TIMESTAMP_COLUMN, *JOINT_COLUMNS, *(VELOCITY_COLUMNS if has_velocities else ())]
    index = _check_columns(table, expected, [], "joint log")
    timestamps = _timestamps(table, index[TIMESTAMP_COLUMN])
    q = np.column_stack([_floats(table, index[name], name, False) for name in JOINT_COLUMNS]) * scale
    where = _first_over(table, q, MAX_PLAUSIBLE_ANGLE_RAD)
    if where is not None:
        row, joint = where
        raise RecordingError(f"{table.where(row, JOINT_COLUMNS[joint])}: {q[row, joint] / scale:g} {angle_unit} "
                             f"is beyond 2 pi + 0.5 rad; this looks like degrees"
                             + (" (pass angle_unit='deg', on the command line --angle-unit deg)" if angle_unit == "rad" else ""))
    dq = None
    if has_velocities:
        dq = np.column_stack([_floats(table, index[name], name, False) for name in VELOCITY_COLUMNS]) * scale
        where = _first_over(table, dq, MAX_PLAUSIBLE_JOINT_RATE)
        if where is not None:
            row, joint = where
            raise RecordingError(f"{table.where(row, VELOCITY_COLUMNS[joint])}: {dq[row, joint] / scale:g} "
                                 f"{angle_unit}/s is beyond {MAX_PLAUSIBLE_JOINT_RATE:g} rad/s; "
                                 f"this looks like deg/s" + (" (pass angle_unit='deg', on the command line --angle-unit deg)" if angle_unit == "rad" else ""))
    return JointLog(timestamps, q, dq)


def _marker_columns(table: _Table) -> tuple[list[str], dict[str, dict[str, int]]]:
    index = table.column_index()
    if TIMESTAMP_COLUMN not in index:
        raise RecordingError(f"{table.source}: line {table.header_line}: tracker log is missing column "
                             f"{TIMESTAMP_COLUMN!r}")
    names: list[str] = []
    columns: dict[str, dict[str, int]] = {}
    for position, column in enumerate(table.header):
        if column == TIMESTAMP_COLUMN:
            continue
        marker, _, suffix = column.rpartition("_")
        if not marker or suffix not in POSITION_SUFFIXES + QUATERNION_SUFFIXES:
            raise RecordingError(f"{table.source}: line {table.header_line}: unexpected column {column!r} in a "
                                 f"tracker log (expected <marker>_x/_y/_z and optionally _qw/_qx/_qy/_qz)")
        if marker not in columns:
            names.append(marker)
            columns[marker] = {}
        columns[marker][suffix] = position
    if not names:
        raise RecordingError(f"{table.source}: line {table.header_line}: tracker log has no marker columns")
    for marker in names:
        present = columns[marker]
        missing = [f"{marker}_{s}" for s in POSITION_SUFFIXES if s not in present]
        if missing:
            raise RecordingError(f"{table.source}: line {table.header_line}: tracker log is missing column(s) "
                                 f"{', '.join(missing)}")
        quaternion = [s for s in QUATERNION_SUFFIXES if s in present]
        if quaternion and len(quaternion) != 4:
            missing = [f"{marker}_{s}" for s in QUATERNION_SUFFIXES if s not in present]
            raise RecordingError(f"{table.source}: line {table.header_line}: marker {marker!r} has a partial "
                                 f"quaternion, missing column(s) {', '.join(missing)}")
    return names, columns


def read_tracker_log(path: str | os.PathLike[str], length_unit: str = "m") -> TrackerLog:
    """Read a tracker log CSV; ``length_unit`` ("m", "cm" or "mm") is the unit of x y z in the file.

    Returns metres; lost markers (empty or NaN cells) are NaN. A marker must be
    wholly present or wholly lost in a row (partial coordinates are an error).
    """
    scale = _unit(LENGTH_UNITS, length_unit, "length")
    table = _read_table(path)
    names, columns = _marker_columns(table)
    timestamps = _timestamps(table, table.column_index()[TIMESTAMP_COLUMN])
    count = len(table.rows)
    positions = np.empty((count, len(names), 3))
    with_quaternions = any("qw" in columns[name] for name in names)
    quaternions = np.full((count, len(names), 4), np.nan) if with_quaternions else None
    for k, marker in enumerate(names):
        for axis, suffix in enumerate(POSITION_SUFFIXES):
            positions[:, k, axis] = _floats(table, columns[marker][suffix], f"{marker}_{suffix}", True)
        lost = np.isnan(positions[:, k])
        partial = np.any(lost, axis=1) & ~np.all(lost, axis=1)
        if np.any(partial):
            row = int(np.argmax(partial))
            raise RecordingError(f"{table.where(row)}: marker {marker!r} has only some of x, y, z; "
                                 f"a lost marker must have all three empty or NaN")
        where = _first_over(table, positions[:, k] * scale, MAX_PLAUSIBLE_DISTANCE_M)
        if where is not None:
            row, axis = where
            raise RecordingError(f"{table.where(row, f'{marker}_{POSITION_SUFFIXES[axis]}')}: "
                                 f"{positions[row, k, axis]:g} {length_unit} is beyond "
                                 f"{MAX_PLAUSIBLE_DISTANCE_M:g} m from the camera; this looks like millimetres"
                                 + (" (pass length_unit='mm', on the command line --length-unit mm)" if length_unit == "m" else ""))
        if quaternions is not None and "qw" in columns[marker]:
            for axis, suffix in enumerate(QUATERNION_SUFFIXES):
                quaternions[:, k, axis] = _floats(table, columns[marker][suffix], f"{marker}_{suffix}", True)
            norm = np.linalg.norm(quaternions[:, k], axis=1)
            bad = np.isfinite(norm) & (np.abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE)
            if np.any(bad):
                row = int(np.argmax(bad))
                raise RecordingError(f"{table.where(row)}: quaternion of marker {marker!r} has norm "
                                     f"{norm[row]:.6g}, not 1")
            quaternions[:, k] /= norm[:, None]
    return TrackerLog(timestamps, names, positions * scale, quaternions)


# --------------------------------------------------------------------------------------
# CSV writing (full precision: repr of each float)
# --------------------------------------------------------------------------------------
def _cell(value: float) -> str:
    return "" if math.isnan(value) else repr(float(value))


def _comment_lines(comment: str | None) -> str:
    if not comment:
        return ""
    return "".join(f"# {line}\n" for line in comment.splitlines())


def joint_log_header(with_velocities: bool) -> str:
    return ",".join([TIMESTAMP_COLUMN, *JOINT_COLUMNS, *(VELOCITY_COLUMNS if with_velocities else ())])


def write_joint_log(path: str | os.PathLike[str], log: JointLog, comment: str | None = None) -> None:
    """Write ``log`` as a joint log CSV (radians, rad/s, integer ns), full float precision."""
    values = log.q if log.dq is None else np.hstack([log.q, log.dq])
    with open(path, "w", newline="") as handle:
        handle.write(_comment_lines(comment))
        handle.write(joint_log_header(log.dq is not None) + "\n")
        handle.writelines(f"{stamp}," + ",".join(map(_cell, row)) + "\n"
                          for stamp, row in zip(log.timestamps_ns.tolist(), values.tolist(), strict=True))


def tracker_log_header(marker_names: list[str], with_quaternions: bool) -> str:
    columns = [TIMESTAMP_COLUMN]
    for name in marker_names:
        columns += [f"{name}_{s}" for s in POSITION_SUFFIXES]
        if with_quaternions:
            columns += [f"{name}_{s}" for s in QUATERNION_SUFFIXES]
    return ",".join(columns)


def write_tracker_log(path: str | os.PathLike[str], log: TrackerLog, comment: str | None = None) -> None:
    """Write ``log`` as a tracker log CSV (metres, integer ns); lost markers become empty cells."""
    for name in log.marker_names:
        if "," in name or not name or name != name.strip():
            raise RecordingError(f"marker name {name!r} cannot be a CSV column prefix")
    parts = [log.positions]
    if log.quaternions is not None:
        parts.append(log.quaternions)
    values = np.concatenate(parts, axis=2).reshape(len(log), -1)
    with open(path, "w", newline="") as handle:
        handle.write(_comment_lines(comment))
        handle.write(tracker_log_header(log.marker_names, log.quaternions is not None) + "\n")
        handle.writelines(f"{stamp}," + ",".join(map(_cell, row)) + "\n"
                          for stamp, row in zip(log.timestamps_ns.tolist(), values.tolist(), strict=True))


class JointLogWriter:
    """Write a joint log row by row while recording, so a crash loses at most the last few rows.

    The file is flushed to the operating system every ``flush_every`` rows or
    ``flush_interval_s`` seconds (whichever comes first) and on close. Use as a
    context manager::

        with JointLogWriter("joints.csv", with_velocities=True) as log:
            log.append(time.time_ns(), q, dq)
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        with_velocities: bool = False,
        comment: str | None = None,
        flush_every: int = 10,
        flush_interval_s: float = 0.1,
    ) -> None:
        self.path = Path(path)
        self.with_velocities = with_velocities
        self.flush_every = max(1, int(flush_every))
        self.flush_interval_s = float(flush_interval_s)
        self.rows_written = 0
        self._pending = 0
        self._last_flush = time.monotonic()
        self._last_timestamp: int | None = None
        self._handle: TextIO | None = open(self.path, "w", newline="")  # closed in close()
        self._handle.write(_comment_lines(comment))
        self._handle.write(joint_log_header(with_velocities) + "\n")
        self._handle.flush()

    def append(self, timestamp_ns: int, q: ArrayLike, dq: ArrayLike | None = None) -> None:
        """Append one sample: integer ns timestamp (strictly increasing), q in rad, dq in rad/s."""
        if self._handle is None:
            raise RecordingError(f"{self.path}: joint log writer is closed")
        stamp = int(timestamp_ns)
        if stamp != timestamp_ns:
            raise RecordingError(f"timestamp must be integer nanoseconds, got {timestamp_ns!r}")
        if self._last_timestamp is not None and stamp <= self._last_timestamp:
            raise RecordingError(f"{self.path}: timestamp {stamp} ns is not after the previous {self._last_timestamp} ns")
        values = np.asarray(q, dtype=float).reshape(-1)
        if values.shape != (JOINT_COUNT,):
            raise RecordingError(f"q must have {JOINT_COUNT} joint angles, got shape {np.shape(q)}")
        if self.with_velocities:
            if dq is None:
                raise RecordingError("this joint log records velocities: append(timestamp_ns, q, dq)")
            rates = np.asarray(dq, dtype=float).reshape(-1)
            if rates.shape != (JOINT_COUNT,):
                raise RecordingError(f"dq must have {JOINT_COUNT} joint velocities, got shape {np.shape(dq)}")
            values = np.concatenate([values, rates])
        elif dq is not None:
            raise RecordingError("this joint log was opened without velocities (with_velocities=False)")
        if not np.all(np.isfinite(values)):
            raise RecordingError(f"joint sample at {stamp} ns contains NaN or infinite values")
        self._handle.write(f"{stamp}," + ",".join(repr(v) for v in values.tolist()) + "\n")
        self._last_timestamp = stamp
        self.rows_written += 1
        self._pending += 1
        now = time.monotonic()
        if self._pending >= self.flush_every or now - self._last_flush >= self.flush_interval_s:
            self.flush()

    def flush(self) -> None:
        if self._handle is not None:
            self._handle.flush()
            self._pending = 0
            self._last_flush = time.monotonic()

    def close(self) -> None:
        if self._handle is not None:
            self._handle.flush()
            self._handle.close()
            self._handle = None

    def __enter__(self) -> JointLogWriter:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - best effort
        handle = getattr(self, "_handle", None)
        if handle is not None:
            handle.close()


# --------------------------------------------------------------------------------------
# ROS bags (optional: needs the ``rosbags`` package, ``pip install powerball-pin[rosbag]``)
# --------------------------------------------------------------------------------------
JOINT_STATE_TYPE = "sensor_msgs/msg/JointState"
POSE_STAMPED_TYPE = "geometry_msgs/msg/PoseStamped"


@contextmanager
def _open_bag(path: str | os.PathLike[str]) -> Iterator[Any]:
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise RecordingError("reading ROS bags needs the rosbags package: pip install rosbags") from None
    bag = Path(path)
    if not bag.exists():
        raise RecordingError(f"{bag}: no such ROS bag (a ROS 1 .bag file or a ROS 2 bag directory)")
    try:
        reader = AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        reader.open()
    except Exception as error:  # rosbags raises its own error types for unreadable bags
        raise RecordingError(f"{bag}: not a readable ROS bag: {error}") from None
    try:
        yield reader
    finally:
        reader.close()


def _stamp_ns(message: object, bag_time_ns: int, stamp: str) -> int:
    if stamp == "bag":
        return int(bag_time_ns)
    header = message.header.stamp  # type: ignore[attr-defined]
    return int(header.sec) * 1_000_000_000 + int(header.nanosec)


def _topics(reader: object, msgtype: str, topics: list[str] | None, source: str) -> list[object]:
    connections = [c for c in reader.connections if c.msgtype == msgtype]  # type: ignore[attr-defined]
    available = sorted({c.topic for c in connections})
    if topics is not None:
        missing = [topic for topic in topics if topic not in available]
        if missing:
            raise RecordingError(f"{source}: no {msgtype} topic {', '.join(missing)} (found: "
                                 f"{', '.join(available) or 'none'})")
        connections = [c for c in connections if c.topic in topics]
    if not connections:
        raise RecordingError(f"{source}: no {msgtype} messages in the bag")
    return connections


def _unique_stamps(stamps: NDArray[np.int64], source: str, topic: str) -> NDArray[np.intp]:
    """Indices that sort by stamp and keep the first of repeated stamps (warning if any repeat)."""
    order = np.argsort(stamps, kind="stable")
    keep = np.ones(order.size, dtype=bool)
    keep[1:] = np.diff(stamps[order]) != 0
    if not keep.all():
        warnings.warn(f"{source}: topic {topic}: {int((~keep).sum())} messages repeat an earlier timestamp and "
                      f"were dropped", RuntimeWarning, stacklevel=3)
    return order[keep]


def read_rosbag_joint_log(
    path: str | os.PathLike[str], topic: str | None = None, joint_names: list[str] | None = None,
    stamp: str = "header",
) -> JointLog:
    """Joint log from ``sensor_msgs/JointState`` messages of a ROS 1 or ROS 2 bag (radians, rad/s).

    ``topic``: the JointState topic (default: the only one in the bag). ``joint_names``:
    the six joints in q1..q6 order (default: the order of the first message).
    ``stamp``: "header" (``header.stamp``, the driver's time) or "bag" (receive time).
    """
    if stamp not in ("header", "bag"):
        raise RecordingError(f"stamp must be 'header' or 'bag', got {stamp!r}")
    source = str(path)
    with _open_bag(path) as reader:
        connections = _topics(reader, JOINT_STATE_TYPE, None if topic is None else [topic], source)
        topics = sorted({c.topic for c in connections})
        if len(topics) > 1:
            raise RecordingError(f"{source}: several JointState topics ({', '.join(topics)}); choose one with topic=")
        stamps: list[int] = []
        rows: list[NDArray[np.float64]] = []
        rates: list[NDArray[np.float64] | None] = []
        names = list(joint_names) if joint_names is not None else None
        for index, (connection, bag_time, raw) in enumerate(reader.messages(connections=connections)):
            message = reader.deserialize(raw, connection.msgtype)
            message_names = list(message.name)
            if names is None:
                names = message_names if message_names else [f"joint_{i}" for i in range(1, JOINT_COUNT + 1)]
            if len(names) != JOINT_COUNT:
                raise RecordingError(f"{source}: topic {topics[0]}: {len(names)} joints {names}; give the six "
                                     f"joint_names in q1..q6 order")
            if message_names:
                try:
                    select = [message_names.index(name) for name in names]
                except ValueError:
                    raise RecordingError(f"{source}: topic {topics[0]}: message {index} has joints {message_names}, "
                                         f"not all of {names}") from None
            else:
                select = list(range(JOINT_COUNT))
            position = np.asarray(message.position, dtype=float)
            if position.size < len(select) or max(select) >= position.size:
                raise RecordingError(f"{source}: topic {topics[0]}: message {index} has {position.size} positions")
            velocity = np.asarray(message.velocity, dtype=float)
            stamps.append(_stamp_ns(message, bag_time, stamp))
            rows.append(position[select])
            rates.append(velocity[select] if velocity.size == position.size else None)
    stamps_array = np.array(stamps, dtype=np.int64)
    keep = _unique_stamps(stamps_array, source, topics[0])
    q = np.array(rows)[keep]
    dq = None if any(rate is None for rate in rates) else np.array(rates)[keep]
    if not np.all(np.isfinite(q)):
        raise RecordingError(f"{source}: topic {topics[0]}: NaN or infinite joint positions")
    if np.any(np.abs(q) > MAX_PLAUSIBLE_ANGLE_RAD):
        raise RecordingError(f"{source}: topic {topics[0]}: joint positions up to {np.abs(q).max():g} rad look "
                             f"like degrees (JointState is radians)")
    if dq is not None and not np.all(np.isfinite(dq)):
        dq = None
    return JointLog(stamps_array[keep], q, dq)


def _marker_name(topic: str) -> str:
    parts = [part for part in topic.split("/") if part]
    if len(parts) > 1 and parts[-1] in ("pose", "pose_stamped", "position"):
        return parts[-2]
    return parts[-1] if parts else topic


def read_rosbag_tracker_log(
    path: str | os.PathLike[str], topics: list[str] | None = None, marker_names: list[str] | None = None,
    stamp: str = "header",
) -> TrackerLog:
    """Tracker log from ``geometry_msgs/PoseStamped`` topics of a ROS 1 or ROS 2 bag, one topic per marker.

    Positions in metres (the message's frame is the camera frame), orientations
    as (w, x, y, z). Frames are the union of all stamps; a marker absent at a
    stamp is NaN (lost). Marker names default to the topic names' last part
    (``/tracker/tool/pose`` -> ``tool``).
    """
    if stamp not in ("header", "bag"):
        raise RecordingError(f"stamp must be 'header' or 'bag', got {stamp!r}")
    source = str(path)
    with _open_bag(path) as reader:
        connections = _topics(reader, POSE_STAMPED_TYPE, topics, source)
        topic_list = list(topics) if topics is not None else sorted({c.topic for c in connections})
        names = list(marker_names) if marker_names is not None else [_marker_name(t) for t in topic_list]
        if len(names) != len(topic_list) or len(set(names)) != len(names):
            raise RecordingError(f"{source}: marker names {names} must be unique, one per topic {topic_list}")
        data: dict[str, tuple[list[int], list[list[float]]]] = {t: ([], []) for t in topic_list}
        for connection, bag_time, raw in reader.messages(connections=connections):
            message = reader.deserialize(raw, connection.msgtype)
            position, orientation = message.pose.position, message.pose.orientation
            stamps, values = data[connection.topic]
            stamps.append(_stamp_ns(message, bag_time, stamp))
            values.append([position.x, position.y, position.z, orientation.w, orientation.x, orientation.y,
                           orientation.z])
    per_topic = {}
    for topic in topic_list:
        stamps = np.array(data[topic][0], dtype=np.int64)
        keep = _unique_stamps(stamps, source, topic)
        per_topic[topic] = (stamps[keep], np.array(data[topic][1], dtype=float).reshape(-1, 7)[keep])
    all_stamps = np.unique(np.concatenate([stamps for stamps, _ in per_topic.values()]))
    values = np.full((all_stamps.size, len(topic_list), 7), np.nan)
    for k, topic in enumerate(topic_list):
        stamps, rows = per_topic[topic]
        values[np.searchsorted(all_stamps, stamps), k] = rows
    positions, quaternions = values[..., :3], values[..., 3:]
    if np.any(np.abs(positions[np.isfinite(positions)]) > MAX_PLAUSIBLE_DISTANCE_M):
        raise RecordingError(f"{source}: marker positions beyond {MAX_PLAUSIBLE_DISTANCE_M:g} m look like "
                             f"millimetres (PoseStamped is metres)")
    norm = np.linalg.norm(quaternions, axis=2)
    with np.errstate(invalid="ignore"):
        quaternions = np.where((norm > 0)[..., None], quaternions / norm[..., None], np.nan)
    return TrackerLog(all_stamps, names, positions, quaternions)
