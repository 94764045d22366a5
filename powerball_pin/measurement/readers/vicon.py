"""Vicon Nexus CSV export, the Trajectories section (Export > CSV, with Trajectories ticked).

Layout of a section (Nexus writes Devices, Trajectories, Model Outputs, ... one after
another, separated by a blank line)::

    Trajectories
    100                                   <- frame rate, Hz
    ,,Subject:M1,,,Subject:M2,,,          <- marker names, each over its X, Y, Z
    Frame,Sub Frame,X,Y,Z,X,Y,Z
    ,,mm,mm,mm,mm,mm,mm                   <- units
    1,0,12.3,45.6,78.9,,,                 <- a gap is blank cells

Read: the Trajectories section only. Lengths in the units row (mm in Nexus),
converted to metres; a gap (blank cells) is a lost marker. Time: frame ``f`` and
sub-frame ``s`` at ``(f - 1 + s / n) / rate`` with ``n`` the sub-frames per frame
(1 for trajectories), from frame 1. The CSV has no absolute start time, so times
are from the capture's first frame.
"""

from __future__ import annotations

import csv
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
    unique_names,
)
from .project_csv import open_text
from .text_table import read_rows

SECTION = "Trajectories"


def read_vicon_csv(path: str | os.PathLike[str], length_unit: str | None = None,
                   absolute_time: bool = True) -> TrackerExport:
    """Read the Trajectories section of a Vicon Nexus CSV export (metres, ns, NaN = gap).

    Args:
        path: the export.
        length_unit: override the units row ("m", "cm", "mm").
        absolute_time: unused (a Nexus CSV has no absolute start time); accepted for a common
            signature.

    Returns:
        A :class:`TrackerExport` whose notes state the units and time base.

    Raises:
        RecordingError: no Trajectories section, or a malformed one, naming the line.
    """
    source = str(path)
    with open_text(path) as handle:
        number = 0
        found = 0
        for line in iter(handle.readline, ""):
            number += 1
            if line.split(",")[0].strip() == SECTION:
                found = number
                break
        if not found:
            raise RecordingError(
                f"{source}: no '{SECTION}' section (export the trajectories to CSV from Nexus)"
            )
        header = []
        for _ in range(4):
            text = handle.readline()
            number += 1
            header.append([cell.strip() for cell in next(csv.reader([text.rstrip("\r\n")]), [])])
        rate_cells, name_cells, axis_cells, unit_cells = header
        try:
            rate = float(rate_cells[0])
        except (ValueError, IndexError):
            raise RecordingError(f"{source}: line {found + 1}: expected the frame rate (Hz) under "
                                 f"'{SECTION}', got {','.join(rate_cells)[:40]!r}") from None
        if not (rate > 0 and math.isfinite(rate)):
            raise RecordingError(
                f"{source}: line {found + 1}: frame rate {rate:g} Hz is not a positive number"
            )
        if axis_cells[:2] != ["Frame", "Sub Frame"]:
            raise RecordingError(
                f"{source}: line {found + 3}: expected 'Frame,Sub Frame,X,Y,Z,...', got "
                f"{','.join(axis_cells)[:60]!r}"
            )
        body = read_rows(handle, source, axis_cells, number + 1, stop_at_blank=True)
    if len(body) == 0:
        raise RecordingError(f"{source}: no data rows in the {SECTION} section (line {found})")
    width = len(axis_cells)
    name_cells = (name_cells + [""] * width)[:width]
    unit_cells = (unit_cells + [""] * width)[:width]
    markers: list[tuple[str, int]] = []
    for index in range(2, width - 2):
        if name_cells[index] and [a.upper() for a in axis_cells[index : index + 3]] == [
            "X",
            "Y",
            "Z",
        ]:
            markers.append((name_cells[index], index))
    if not markers:
        raise RecordingError(f"{source}: line {found + 2}: no marker names over X, Y, Z columns")
    units = {unit_cells[index + axis] for _, index in markers for axis in range(3)}
    if length_unit is None and len(units) != 1:
        raise RecordingError(
            f"{source}: line {found + 4}: mixed or missing length units {sorted(units)}; pass the "
            f"unit (--length-unit)"
        )
    short, scale = length_scale(length_unit or units.pop(), source, f"line {found + 4}: ")
    positions = np.stack([body.values[:, index:index + 3] for _, index in markers], axis=1)
    if np.isinf(positions).any():
        row = int(np.argwhere(np.isinf(positions))[0][0])
        raise RecordingError(f"{source}: line {body.lines[row]}: infinite coordinate")
    positions[np.isnan(positions).any(axis=2)] = np.nan
    positions *= scale
    check_plausible(positions, source, short)
    frames, sub_frames = body.values[:, 0], body.values[:, 1]
    if not (np.all(np.isfinite(frames)) and np.all(np.isfinite(sub_frames))):
        row = int(np.argmax(~(np.isfinite(frames) & np.isfinite(sub_frames))))
        raise RecordingError(
            f"{source}: line {body.lines[row]}: Frame and Sub Frame must be numbers"
        )
    per_frame = float(sub_frames.max()) + 1.0
    times = frame_times_ns(frames + sub_frames / per_frame, rate, 1.0, 0, source)
    check_increasing(times, body.lines, source)
    notes = [f"lengths in {short} ({'given' if length_unit else 'units row'}), converted to m",
             f"time from Frame and Sub Frame at {rate:g} Hz, frame 1 = 0 s",
             "no absolute start in a Nexus CSV: times are from the first frame"]
    names = unique_names([name for name, _ in markers])
    return TrackerExport(TrackerLog(times, names, positions), "vicon", notes, False)
