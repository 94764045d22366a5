"""Laser-tracker point lists: one measured point per row, at static poses.

Layout (CSV; the columns are matched by name, case-insensitively, order free)::

    # optional comment lines
    pose,name,x,y,z
    1,SMR_A,1203.512,-401.220,655.003
    1,SMR_B,1250.004,-398.771,702.950
    2,SMR_A,...

``pose`` is an integer pose index (the arm stood still at each pose while the points
were measured), ``name`` the target (reflector) name, ``x y z`` its coordinates in
mm (``length_unit`` to change). A target not measured at a pose, or a row with empty
coordinates, is a lost marker there. Result: one frame per pose, sorted by index,
at ``pose x 1 s`` (a placeholder time base: ``powerball calibrate`` pairs the k-th
pose with the k-th joint-log row and uses the joint row's timestamp).
"""

from __future__ import annotations

import csv
import math
import os

import numpy as np

from ..logs import RecordingError, TrackerLog
from .formats import TrackerExport, check_plausible, length_scale
from .project_csv import open_text

POSE_PERIOD_NS = 1_000_000_000
COLUMNS = ("pose", "name", "x", "y", "z")


def read_point_list(path: str | os.PathLike[str], length_unit: str | None = None,
                    absolute_time: bool = True) -> TrackerExport:
    """Read a laser-tracker point list as a static-pose tracker log (metres, NaN = not measured).

    Args:
        path: the CSV file.
        length_unit: the coordinates' unit, default "mm".
        absolute_time: unused (point lists carry no time); accepted for a common signature.

    Returns:
        A :class:`TrackerExport`; its log has one frame per pose at ``pose index x 1 s``.

    Raises:
        RecordingError: missing columns, a non-integer pose, a repeated (pose, name), naming the
            line.
    """
    source = str(path)
    short, scale = length_scale(length_unit or "mm", source)
    points: dict[tuple[int, str], tuple[float, float, float] | None] = {}
    names: list[str] = []
    with open_text(path) as handle:
        reader = csv.reader(handle)
        index: dict[str, int] | None = None
        for cells in reader:
            number = reader.line_num
            if not cells or not "".join(cells).strip() or cells[0].lstrip().startswith("#"):
                continue
            cells = [cell.strip() for cell in cells]
            if index is None:
                lowered = [cell.lower() for cell in cells]
                missing = [name for name in COLUMNS if name not in lowered]
                if missing:
                    raise RecordingError(
                        f"{source}: line {number}: point list header is missing column(s) "
                        f"{', '.join(missing)} (expected {','.join(COLUMNS)})"
                    )
                index = {name: lowered.index(name) for name in COLUMNS}
                width = len(cells)
                continue
            if len(cells) != width:
                raise RecordingError(
                    f"{source}: line {number}: has {len(cells)} cells, the header has {width}"
                )
            pose = _pose(cells[index["pose"]], source, number)
            name = cells[index["name"]]
            if not name:
                raise RecordingError(f"{source}: line {number}, column 'name': is empty")
            values = [_coordinate(cells[index[axis]], source, number, axis) for axis in "xyz"]
            if (pose, name) in points:
                raise RecordingError(
                    f"{source}: line {number}: point {name!r} measured twice at pose {pose}"
                )
            nan = [math.isnan(v) for v in values]
            if any(nan) and not all(nan):
                raise RecordingError(
                    f"{source}: line {number}: point {name!r} has only some of x, y, z"
                )
            points[(pose, name)] = None if all(nan) else (values[0], values[1], values[2])
            if name not in names:
                names.append(name)
    if index is None:
        raise RecordingError(
            f"{source}: empty point list (expected a header {','.join(COLUMNS)} and rows)"
        )
    if not points:
        raise RecordingError(f"{source}: no points after the header")
    poses = sorted({pose for pose, _ in points})
    positions = np.full((len(poses), len(names), 3), np.nan)
    row_of = {pose: row for row, pose in enumerate(poses)}
    column_of = {name: k for k, name in enumerate(names)}
    for (pose, name), value in points.items():
        if value is not None:
            positions[row_of[pose], column_of[name]] = value
    positions *= scale
    check_plausible(positions, source, short)
    times = np.array(poses, dtype=np.int64) * POSE_PERIOD_NS
    notes = [
        f"lengths in {short}, converted to m",
        f"{len(poses)} static poses, {len(names)} targets; a target not "
        "measured at a pose is lost there",
        "time: pose index x 1 s (paired with the joint log row by row)",
    ]
    return TrackerExport(TrackerLog(times, names, positions), "points", notes, False)


def _pose(cell: str, source: str, number: int) -> int:
    try:
        value = int(cell)
    except ValueError:
        raise RecordingError(
            f"{source}: line {number}, column 'pose': {cell[:40]!r} is not an integer pose index"
        ) from None
    if not -(10**9) < value < 10**9:
        raise RecordingError(
            f"{source}: line {number}, column 'pose': {cell[:40]!r} is out of range"
        )
    return value


def _coordinate(cell: str, source: str, number: int, axis: str) -> float:
    if not cell:
        return math.nan
    try:
        value = float(cell)
    except ValueError:
        raise RecordingError(
            f"{source}: line {number}, column {axis!r}: {cell[:40]!r} is not a number"
        ) from None
    if math.isinf(value):
        raise RecordingError(f"{source}: line {number}, column {axis!r}: infinite value")
    return value
