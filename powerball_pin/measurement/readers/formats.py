"""Tracker export formats: detection from the file's header, dispatch to the reader, and the shared
conversions.

Every reader returns a :class:`TrackerExport`: the :class:`TrackerLog` (metres, integer
nanoseconds, NaN = lost) and notes saying how the file's units, gaps and time base were
converted. Time: with a frame rate, frame ``f`` is at ``start + (f - f0) / rate`` (rounded
to integer ns, ``f0`` the format's first frame number); ``start`` is the export's absolute
capture start (ns since the Unix epoch, UTC) when it has one and ``absolute_time`` is
True, else 0 (the capture start). A start written in local time without a zone is taken in
this machine's time zone (the notes say so).
"""

from __future__ import annotations

import csv
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ...input_files import TABLE_BYTES, InputFileError, open_input
from ..logs import LENGTH_UNITS, MAX_PLAUSIBLE_DISTANCE_M, RecordingError, TrackerLog

TRACKER_FORMATS: tuple[str, ...] = ("csv", "motive", "vicon", "qualisys", "c3d", "points", "rosbag")
"""Names accepted by ``--tracker-format`` (and ``auto``)."""

FORMAT_TITLES: dict[str, str] = {
    "csv": "the project's tracker CSV",
    "motive": "OptiTrack Motive CSV export",
    "vicon": "Vicon Nexus CSV trajectories",
    "qualisys": "Qualisys QTM TSV (3D)",
    "c3d": "C3D file",
    "points": "laser-tracker point list",
    "rosbag": "ROS bag (PoseStamped topics)",
}

UNIT_NAMES: dict[str, str] = {
    "m": "m",
    "meters": "m",
    "metres": "m",
    "meter": "m",
    "cm": "cm",
    "centimeters": "cm",
    "centimetres": "cm",
    "mm": "mm",
    "millimeters": "mm",
    "millimetres": "mm",
}


@dataclass(frozen=True)
class TrackerExport:
    """A tracker log read from a vendor export, with what was converted (for the user and
    report.json)."""

    log: TrackerLog
    format: str
    notes: list[str] = field(default_factory=list)
    absolute_start: bool = False
    """True when the timestamps are the export's absolute capture time (ns since the Unix epoch)."""


def length_scale(unit: str, source: str, where: str = "") -> tuple[str, float]:
    """The short name and factor to metres of a length unit as exports write it ("Millimeters",
    "mm", ...).

    Args:
        unit: the unit text.
        source: the file, for messages.
        where: the place in the file, for messages (e.g. ``"line 3: "``).

    Returns:
        (short unit "m", "cm" or "mm", factor to metres).

    Raises:
        RecordingError: an unknown unit.
    """
    key = unit.strip().lower()
    if key not in UNIT_NAMES:
        raise RecordingError(f"{source}: {where}length unit {unit[:30]!r} is not one of m, cm, mm")
    short = UNIT_NAMES[key]
    return short, LENGTH_UNITS[short]


def frame_times_ns(frames: NDArray[np.float64], rate_hz: float, first_frame: float, start_ns: int,
                   source: str = "tracker export") -> NDArray[np.int64]:
    """Frame times ``start_ns + round((frame - first_frame) / rate_hz * 1e9)``.

    Args:
        frames: frame numbers.
        rate_hz: the frame rate, Hz.
        first_frame: the frame number at ``start_ns``.
        start_ns: the time of the first frame, integer ns.
        source: the file, for messages.

    Returns:
        int64 nanoseconds, one per frame.

    Raises:
        RecordingError: a rate that is not positive and finite, or times beyond the int64 range.
    """
    if not (rate_hz > 0 and np.isfinite(rate_hz)):
        raise RecordingError(f"{source}: frame rate must be positive and finite, got {rate_hz!r}")
    offsets = np.round((np.asarray(frames, dtype=float) - first_frame) * (1e9 / rate_hz))
    if offsets.size and not np.all(np.abs(offsets) < 4e18):
        raise RecordingError(
            f"{source}: frame numbers up to {np.nanmax(np.abs(frames)):.4g} at {rate_hz:g} Hz give "
            "times beyond "
            "the int64 nanosecond range"
        )
    return offsets.astype(np.int64) + np.int64(start_ns)


def local_time_ns(text: str, formats: tuple[str, ...]) -> int | None:
    """ns since the epoch of a local date-time (this machine's zone).

    Args:
        text: the date-time text.
        formats: ``strptime`` patterns to try in order.

    Returns:
        Integer nanoseconds (microsecond resolution), or None when no pattern matches.
    """
    for pattern in formats:
        try:
            moment = datetime.strptime(text.strip(), pattern)
        except ValueError:
            continue
        return round(moment.timestamp() * 1e6) * 1000
    return None


def check_plausible(positions: NDArray[np.float64], source: str, unit: str) -> None:
    """Refuse coordinates beyond 10 m after conversion (a unit the file misstates).

    Args:
        positions: positions after conversion, m (NaN = lost).
        source: the file, for messages.
        unit: the unit converted from, for messages.

    Raises:
        RecordingError: a coordinate beyond :data:`MAX_PLAUSIBLE_DISTANCE_M`.
    """
    finite = positions[np.isfinite(positions)]
    if finite.size and np.abs(finite).max() > MAX_PLAUSIBLE_DISTANCE_M:
        raise RecordingError(
            f"{source}: coordinates up to {np.abs(finite).max():.4g} m after converting from "
            f"{unit}: beyond {MAX_PLAUSIBLE_DISTANCE_M:g} m, is the unit right?"
        )


def check_increasing(
    times: NDArray[np.int64], lines: NDArray[np.int64] | None, source: str
) -> None:
    """Refuse frame times that repeat or go backwards, naming the line (or frame index).

    Args:
        times: frame times, integer ns.
        lines: the 1-based file line of each frame, or None (then the frame index is named).
        source: the file, for messages.

    Raises:
        RecordingError: the first time that does not increase.
    """
    steps = np.diff(times)
    if np.any(steps <= 0):
        row = int(np.argmax(steps <= 0)) + 1
        where = f"line {lines[row]}" if lines is not None else f"frame {row}"
        raise RecordingError(
            f"{source}: {where}: frame time does not increase (frames must be in order and "
            f"not repeat)"
        )


def unique_names(names: list[str], ids: list[str] | None = None) -> list[str]:
    """Names made unique by appending the export's ID (or a counter) to repeats and empty names.

    Args:
        names: marker names as exported.
        ids: the export's marker IDs, or None.

    Returns:
        The names, repeats as ``name#ID`` (``marker#N`` for an empty name).
    """
    result: list[str] = []
    for index, name in enumerate(names):
        candidate = name
        if candidate in result or not candidate:
            suffix = ids[index] if ids and ids[index] else str(index + 1)
            candidate = f"{name or 'marker'}#{suffix}"
        result.append(candidate)
    return result


def detect_format(path: str | os.PathLike[str]) -> str:
    """The export format from the file's first bytes.

    Args:
        path: the file (a directory or ``.bag``/``.db3``/``.mcap`` is a ROS bag).

    Returns:
        One of "rosbag", "c3d", "motive", "vicon", "qualisys", "points", "csv".

    Raises:
        RecordingError: the file cannot be read or its format is not recognised.
    """
    file = Path(path)
    if file.is_dir() or file.suffix.lower() in (".bag", ".db3", ".mcap"):
        return "rosbag"
    try:
        with open_input(file, TABLE_BYTES) as handle:  # regular files only (a FIFO never blocks)
            head = handle.read(4096)
    except InputFileError as error:
        raise RecordingError(str(error)) from None
    if len(head) >= 2 and head[1] == 0x50 and file.suffix.lower() == ".c3d":
        return "c3d"
    if len(head) >= 2 and head[1] == 0x50 and b"\n" not in head[:512]:
        return "c3d"
    text = head.decode("utf-8-sig", errors="replace")
    lines = [
        line.strip() for line in text.splitlines() if line.strip() and not line.startswith("#")
    ]
    first = lines[0] if lines else ""
    if first.startswith("Format Version,"):
        return "motive"
    if first.split(",")[0].strip() in (
        "Trajectories",
        "Devices",
        "Model Outputs",
        "Segments",
        "Joints",
    ):
        return "vicon"
    if first.split("\t")[0] in ("NO_OF_FRAMES", "FILE_VERSION", "NO_OF_CAMERAS"):
        return "qualisys"
    cells = [cell.strip().lower() for cell in first.split(",")]
    if {"pose", "name", "x", "y", "z"} <= set(cells):
        return "points"
    if "timestamp_ns" in cells:
        return "csv"
    raise RecordingError(
        f"{file}: cannot tell the tracker format from its first line {first[:60]!r}; pass "
        f"--tracker-format ({', '.join(TRACKER_FORMATS)})"
    )


def _readers() -> dict[str, Callable[..., TrackerExport]]:
    def csv(
        path: str | os.PathLike[str], length_unit: str | None = None, absolute_time: bool = True
    ) -> TrackerExport:
        from .project_csv import read_tracker_log

        unit = length_unit or "m"
        log = read_tracker_log(path, length_unit=unit)
        return TrackerExport(log, "csv", [f"lengths in {unit}, timestamps integer ns as written"],
                             absolute_start=True)

    def rosbag(path: str | os.PathLike[str], length_unit: str | None = None,
               absolute_time: bool = True) -> TrackerExport:
        from .rosbag import read_rosbag_tracker_log

        log = read_rosbag_tracker_log(path)
        return TrackerExport(
            log, "rosbag", ["PoseStamped in metres, header stamps (ns since the epoch)"], True
        )

    def lazy(module: str, function: str) -> Callable[..., TrackerExport]:
        def read(path: str | os.PathLike[str], **options: object) -> TrackerExport:
            import importlib

            reader = getattr(importlib.import_module(f"{__package__}.{module}"), function)
            return reader(path, **options)  # type: ignore[no-any-return]
        return read

    return {
        "csv": csv,
        "rosbag": rosbag,
        "motive": lazy("motive", "read_motive_csv"),
        "vicon": lazy("vicon", "read_vicon_csv"),
        "qualisys": lazy("qualisys", "read_qualisys_tsv"),
        "c3d": lazy("c3d_file", "read_c3d"),
        "points": lazy("points", "read_point_list"),
    }


def read_tracker_file(
    path: str | os.PathLike[str],
    tracker_format: str = "auto",
    length_unit: str | None = None,
    absolute_time: bool = True,
) -> tuple[TrackerExport, bool]:
    """Read a tracker recording in any supported format.

    Args:
        path: the export.
        tracker_format: one of :data:`TRACKER_FORMATS`, or "auto" to detect it from the header.
        length_unit: override the file's length unit ("m", "cm", "mm"); None uses what the file
            states
            (the project's CSV: metres).
        absolute_time: use the export's absolute capture start when it has one.

    Returns:
        (the export, True if the format was detected rather than given).

    Raises:
        RecordingError: unknown format, undetectable format, or a malformed file (naming file, line,
            column).
    """
    detected = tracker_format == "auto"
    fmt = detect_format(path) if detected else tracker_format
    readers = _readers()
    if fmt not in readers:
        raise RecordingError(
            f"unknown tracker format {fmt!r}; use one of {', '.join(TRACKER_FORMATS)} or auto"
        )
    if not Path(path).exists():
        raise RecordingError(f"{path}: no such file")
    try:
        return readers[fmt](path, length_unit=length_unit, absolute_time=absolute_time), detected
    except UnicodeDecodeError as error:
        raise RecordingError(
            f"{path}: not a UTF-8 text file (is --tracker-format {fmt} right?): {error}"
        ) from None
    except csv.Error as error:
        raise RecordingError(f"{path}: unreadable as {FORMAT_TITLES[fmt]}: {error}") from None
