"""Writers of the project's joint and tracker log CSV files (full precision: ``repr`` of each
float).

Formats: see :mod:`powerball_pin.measurement.readers.project_csv`. Rows are written in blocks, so
memory stays at the log plus one block of text. :class:`JointLogWriter` appends rows while
recording and flushes often, so a crash loses at most the last few rows.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path
from typing import IO, TextIO

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..atomic_output import atomic_file, check_output_file
from .logs import (
    JOINT_COLUMNS,
    JOINT_COUNT,
    POSITION_SUFFIXES,
    QUATERNION_SUFFIXES,
    TIMESTAMP_COLUMN,
    VELOCITY_COLUMNS,
    JointLog,
    RecordingError,
    TrackerLog,
)

WRITE_BLOCK_ROWS = 65536


def _write_rows(
    handle: IO[str], timestamps_ns: NDArray[np.int64], values: NDArray[np.float64]
) -> None:
    for start in range(0, timestamps_ns.size, WRITE_BLOCK_ROWS):
        block = slice(start, start + WRITE_BLOCK_ROWS)
        handle.writelines(
            f"{stamp}," + ",".join(map(_cell, row)) + "\n"
            for stamp, row in zip(
                timestamps_ns[block].tolist(), values[block].tolist(), strict=True
            )
        )


def _cell(value: float) -> str:
    return "" if math.isnan(value) else repr(float(value))


def _comment_lines(comment: str | None) -> str:
    if not comment:
        return ""
    return "".join(f"# {line}\n" for line in comment.splitlines())


def joint_log_header(with_velocities: bool) -> str:
    """The header line of a joint log.

    Args:
        with_velocities: with the dq1..dq6 columns.

    Returns:
        ``timestamp_ns,q1,...,q6[,dq1,...,dq6]`` without a newline.
    """
    return ",".join(
        [TIMESTAMP_COLUMN, *JOINT_COLUMNS, *(VELOCITY_COLUMNS if with_velocities else ())]
    )


def write_joint_log(
    path: str | os.PathLike[str], log: JointLog, comment: str | None = None
) -> None:
    """Write ``log`` as a joint log CSV (rad, rad/s, integer ns), full precision, atomically.

    Args:
        path: the file.
        log: the joint log.
        comment: comment lines written first (``# ...``), or None.

    Raises:
        OSError: the file cannot be written (nothing is left under ``path``).
    """
    values = log.q if log.dq is None else np.hstack([log.q, log.dq])
    with atomic_file(path, "w", newline="") as handle:  # complete or not at all
        handle.write(_comment_lines(comment))
        handle.write(joint_log_header(log.dq is not None) + "\n")
        _write_rows(handle, log.timestamps_ns, values)


def tracker_log_header(marker_names: list[str], with_quaternions: bool) -> str:
    """The header line of a tracker log.

    Args:
        marker_names: the marker names (column prefixes).
        with_quaternions: with the ``_qw/_qx/_qy/_qz`` columns.

    Returns:
        ``timestamp_ns,<m>_x,<m>_y,<m>_z,...`` without a newline.
    """
    columns = [TIMESTAMP_COLUMN]
    for name in marker_names:
        columns += [f"{name}_{s}" for s in POSITION_SUFFIXES]
        if with_quaternions:
            columns += [f"{name}_{s}" for s in QUATERNION_SUFFIXES]
    return ",".join(columns)


def write_tracker_log(
    path: str | os.PathLike[str], log: TrackerLog, comment: str | None = None
) -> None:
    """Write ``log`` as a tracker log CSV (metres, integer ns), atomically; lost markers become
    empty cells.

    Args:
        path: the file.
        log: the tracker log.
        comment: comment lines written first (``# ...``), or None.

    Raises:
        RecordingError: a marker name that cannot be a CSV column prefix (comma, empty, surrounding
            spaces, unprintable).
        OSError: the file cannot be written.
    """
    for name in log.marker_names:
        if "," in name or not name or name != name.strip() or not name.isprintable():
            raise RecordingError(f"marker name {name!r} cannot be a CSV column prefix")
    parts = [log.positions]
    if log.quaternions is not None:
        parts.append(log.quaternions)
    values = np.concatenate(parts, axis=2).reshape(len(log), -1)
    with atomic_file(path, "w", newline="") as handle:  # complete or not at all
        handle.write(_comment_lines(comment))
        handle.write(tracker_log_header(log.marker_names, log.quaternions is not None) + "\n")
        _write_rows(handle, log.timestamps_ns, values)


class JointLogWriter:
    """Write a joint log row by row while recording, so a crash loses at most the last few rows.

    The file is flushed to the operating system every ``flush_every`` rows or
    ``flush_interval_s`` seconds (whichever comes first) and on close. Use as a
    context manager::

        with JointLogWriter("joints.csv", with_velocities=True) as log:
            log.append(time.time_ns(), q, dq)

    Args:
        path: the CSV file to create (overwritten).
        with_velocities: also record joint velocities (rad/s) in each row.
        comment: text written as ``#`` comment lines above the header, or None.
        flush_every: flush after this many rows (at least 1).
        flush_interval_s: flush when this many seconds have passed since the last flush.

    Raises:
        OSError: the file cannot be created.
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
        check_output_file(self.path)  # a regular file, never an input of the command
        self._handle: TextIO | None = open(self.path, "w", newline="")  # closed in close()
        self._handle.write(_comment_lines(comment))
        self._handle.write(joint_log_header(with_velocities) + "\n")
        self._handle.flush()

    def append(self, timestamp_ns: int, q: ArrayLike, dq: ArrayLike | None = None) -> None:
        """Append one sample.

        Args:
            timestamp_ns: integer nanoseconds, strictly increasing.
            q: (6,) joint angles, rad.
            dq: (6,) joint velocities, rad/s, exactly when the writer records velocities.

        Raises:
            RecordingError: a closed writer, a non-integer or non-increasing timestamp, wrong
                shapes, velocities given or missing against ``with_velocities``, NaN or infinite
                values.
        """
        if self._handle is None:
            raise RecordingError(f"{self.path}: joint log writer is closed")
        stamp = int(timestamp_ns)
        if stamp != timestamp_ns:
            raise RecordingError(f"timestamp must be integer nanoseconds, got {timestamp_ns!r}")
        if self._last_timestamp is not None and stamp <= self._last_timestamp:
            raise RecordingError(
                f"{self.path}: timestamp {stamp} ns is not after the previous "
                f"{self._last_timestamp} ns"
            )
        values = np.asarray(q, dtype=float).reshape(-1)
        if values.shape != (JOINT_COUNT,):
            raise RecordingError(f"q must have {JOINT_COUNT} joint angles, got shape {np.shape(q)}")
        if self.with_velocities:
            if dq is None:
                raise RecordingError(
                    "this joint log records velocities: append(timestamp_ns, q, dq)"
                )
            rates = np.asarray(dq, dtype=float).reshape(-1)
            if rates.shape != (JOINT_COUNT,):
                raise RecordingError(
                    f"dq must have {JOINT_COUNT} joint velocities, got shape {np.shape(dq)}"
                )
            values = np.concatenate([values, rates])
        elif dq is not None:
            raise RecordingError(
                "this joint log was opened without velocities (with_velocities=False)"
            )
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
        """Hand the rows written so far to the operating system."""
        if self._handle is not None:
            self._handle.flush()
            self._pending = 0
            self._last_flush = time.monotonic()

    def close(self) -> None:
        """Flush and close the file (idempotent)."""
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
