"""Qualisys Track Manager TSV export of 3D data (File > Export > To TSV, "Include TSV header" on).

Layout (tab-separated, as QTM's motion-data TSV documentation describes it)::

    NO_OF_FRAMES    1000
    NO_OF_CAMERAS   8
    NO_OF_MARKERS   3
    FREQUENCY       120
    NO_OF_ANALOG    0
    ANALOG_FREQUENCY    0
    DESCRIPTION     --
    TIME_STAMP      2023-11-14, 23:13:20.000    1234.5678
    DATA_INCLUDED   3D
    MARKER_NAMES    m1  m2  m3
    TRAJECTORY_TYPES    Measured    Measured    Measured
    Frame   Time    m1 X    m1 Y    m1 Z    ...        <- optional column header row
    1       0.00000 786.729 -34.016 1064.381 ...       <- Frame and Time optional

Read: ``MARKER_NAMES`` in order (``NO_OF_MARKERS`` checked against it), 3D positions
in mm (QTM's TSV unit), converted to metres. A gap is written as 0.000 in all three
coordinates or as blank cells: both are a lost marker. Time: frame ``f`` at
``(f - 1) / FREQUENCY`` from frame 1 (row order when there is no Frame column),
from the ``TIME_STAMP`` date and time (local time of the capture PC, taken in this
machine's zone; QTM itself warns that it marks the start only roughly) when
``absolute_time``.
"""

from __future__ import annotations

import math
import os

import numpy as np

from ..logs import RecordingError, TrackerLog
from .formats import (
    TrackerExport,
    check_increasing,
    check_plausible,
    frame_times_ns,
    length_scale,
    local_time_ns,
)
from .project_csv import open_text
from .text_table import read_rows

TIME_STAMP_FORMATS = (
    "%Y-%m-%d, %H:%M:%S.%f",
    "%Y-%m-%d, %H:%M:%S",
    "%Y-%m-%d %H:%M:%S.%f",
    "%Y-%m-%d %H:%M:%S",
)


def read_qualisys_tsv(path: str | os.PathLike[str], length_unit: str | None = None,
                      absolute_time: bool = True) -> TrackerExport:
    """Read a QTM 3D TSV export (metres, ns, NaN = gap).

    Args:
        path: the export.
        length_unit: override QTM's mm ("m", "cm", "mm").
        absolute_time: timestamps from ``TIME_STAMP`` (ns since the epoch) when it is there.

    Returns:
        A :class:`TrackerExport` whose notes state the units, gap convention and time base.

    Raises:
        RecordingError: a header without ``FREQUENCY`` or ``MARKER_NAMES``, 2D data, or malformed
            rows.
    """
    source = str(path)
    with open_text(path) as handle:
        header, lines, number, position, columns_row = _header(handle)
        handle.seek(position)
        names, rate = _checked_header(header, lines, source)
        first = handle.readline()
        handle.seek(position)
        columns, with_frame = _body_columns(first, names, columns_row, number, source)
        body = read_rows(handle, source, columns, number + 1, "\t")
    if len(body) == 0:
        raise RecordingError(f"{source}: no data rows after the header")
    offset = 2 if with_frame else 0
    short, scale = length_scale(length_unit or "mm", source)
    positions = body.values[:, offset:].reshape(len(body), len(names), 3).copy()
    if np.isinf(positions).any():
        row = int(np.argwhere(np.isinf(positions))[0][0])
        raise RecordingError(f"{source}: line {body.lines[row]}: infinite coordinate")
    lost = np.isnan(positions).any(axis=2) | np.all(positions == 0.0, axis=2)
    positions[lost] = np.nan
    positions *= scale
    check_plausible(positions, source, short)
    frames = body.values[:, 0] if with_frame else np.arange(1, len(body) + 1, dtype=float)
    if not np.all(np.isfinite(frames)):
        raise RecordingError(
            f"{source}: line {body.lines[int(np.argmax(~np.isfinite(frames)))]}: Frame is empty"
        )
    start_ns, absolute = 0, False
    stamp = header.get("TIME_STAMP")
    if absolute_time and stamp:
        parsed = local_time_ns(stamp[0], TIME_STAMP_FORMATS)
        if parsed is not None:
            start_ns, absolute = parsed, True
    times = frame_times_ns(frames, rate, 1.0, start_ns, source)
    check_increasing(times, body.lines, source)
    declared = header.get("NO_OF_FRAMES", [""])[0]
    notes = [
        f"lengths in {short} ({'given' if length_unit else 'QTM TSV unit'}), converted to m",
        "gaps: 0.000 in all three coordinates or blank cells, read as lost",
        f"time from {'Frame numbers' if with_frame else 'row order'} at FREQUENCY {rate:g} Hz, "
        "frame 1 = start",
        f"absolute start: TIME_STAMP {stamp[0]} (local time, this machine's zone)"
        if absolute and stamp
        else "no absolute start used: times are from the first frame",
    ]
    if declared and declared != str(len(body)):
        notes.append(f"NO_OF_FRAMES says {declared}, the file has {len(body)} rows")
    return TrackerExport(TrackerLog(times, names, positions), "qualisys", notes, absolute)


def _header(handle) -> tuple[dict[str, list[str]], dict[str, int], int, int, list[str] | None]:
    """The TSV header: its keyed lines (``FREQUENCY``, ``MARKER_NAMES``, ...), their line
    numbers, the number of header lines, the file position of the first data row and the
    optional column-name row."""
    header: dict[str, list[str]] = {}
    lines: dict[str, int] = {}
    number = 0
    position = handle.tell()
    columns_row: list[str] | None = None
    for text in iter(handle.readline, ""):
        cells = text.rstrip("\r\n").split("\t")
        key = cells[0].strip()
        if not key and len(cells) == 1:
            number += 1
            position = handle.tell()
            continue
        if _is_number(key) or (key == "" and len(cells) > 1 and _is_number(cells[1].strip())):
            break  # the first data row: read it again with the body
        number += 1
        position = handle.tell()
        if key == "Frame" or key.endswith(" X"):
            columns_row = [cell.strip() for cell in cells]
            continue
        header[key] = [cell.strip() for cell in cells[1:]]
        lines[key] = number
    return header, lines, number, position, columns_row


def _checked_header(
    header: dict[str, list[str]], lines: dict[str, int], source: str
) -> tuple[list[str], float]:
    """The marker names and the frame rate (Hz), after checking the header's keys."""
    for needed in ("FREQUENCY", "MARKER_NAMES"):
        if needed not in header:
            raise RecordingError(
                f"{source}: no {needed} line in the TSV header (export with 'Include TSV "
                f"header' on)"
            )
    if header.get("DATA_INCLUDED", ["3D"])[0].upper() != "3D":
        raise RecordingError(f"{source}: line {lines['DATA_INCLUDED']}: DATA_INCLUDED is "
                             f"{header['DATA_INCLUDED'][0]!r}; export 3D data")
    names = [name for name in header["MARKER_NAMES"] if name]
    if "NO_OF_MARKERS" in header and header["NO_OF_MARKERS"][0] != str(len(names)):
        raise RecordingError(
            f"{source}: line {lines['NO_OF_MARKERS']}: NO_OF_MARKERS "
            f"{header['NO_OF_MARKERS'][0]} but MARKER_NAMES lists {len(names)}"
        )
    try:
        rate = float(header["FREQUENCY"][0])
    except (ValueError, IndexError):
        raise RecordingError(
            f"{source}: line {lines['FREQUENCY']}: FREQUENCY "
            f"{' '.join(header['FREQUENCY'])[:20]!r} is not a number (EXT timebase: "
            "re-export with a fixed frequency)"
        ) from None
    if not (rate > 0 and math.isfinite(rate)):
        raise RecordingError(
            f"{source}: line {lines['FREQUENCY']}: FREQUENCY {rate:g} is not a positive number"
        )
    return names, rate


def _body_columns(
    first: str, names: list[str], columns_row: list[str] | None, number: int, source: str
) -> tuple[list[str], bool]:
    """The data rows' column names, from the width of the first row: three per marker, with or
    without leading Frame and Time columns (a trailing tab allowed)."""
    cells = first.rstrip("\r\n").split("\t") if first else []
    allowed = (3 * len(names), 3 * len(names) + 2)
    width = len(cells)
    if cells and cells[-1] == "" and width not in allowed and width - 1 in allowed:
        width -= 1  # a trailing tab
    with_frame = width == 3 * len(names) + 2
    if not with_frame and width != 3 * len(names):
        raise RecordingError(
            f"{source}: line {number + 1}: {width} values, expected {3 * len(names)} "
            f"(3 per marker) or {3 * len(names) + 2} (with Frame and Time)"
        )
    columns = (["Frame", "Time"] if with_frame else []) + [
        f"{n} {a}" for n in names for a in "XYZ"
    ]
    if columns_row is not None and len(columns_row) >= len(columns):
        columns = columns_row[:len(columns)]
    return columns, with_frame


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
