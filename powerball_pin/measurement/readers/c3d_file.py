"""C3D files (the biomechanics binary standard; Vicon, Motive and QTM all export it), via the
``c3d`` package.

Optional: ``pip install 'powerball-pin[c3d]'``; without it :func:`read_c3d` raises
:class:`RecordingError` naming the extra. The ``c3d`` package (pure Python, NumPy
only) reads the header, the ``POINT`` parameters and the frames; this module keeps
the 3D points. Units: ``POINT:UNITS`` (usually mm), converted to metres. A gap is
the C3D convention, a negative residual (the fourth value of a point), read as
lost. Time: frame ``f`` at ``(f - first_frame) / POINT:RATE``, from the first
frame; C3D holds no absolute start time.
"""

from __future__ import annotations

import math
import os
import warnings

import numpy as np

from ...input_files import TABLE_BYTES, InputFileError, open_input
from ..logs import RecordingError, TrackerLog
from .formats import (
    TrackerExport,
    check_increasing,
    check_plausible,
    frame_times_ns,
    length_scale,
    unique_names,
)

EXTRA = "pip install 'powerball-pin[c3d]' (or pip install c3d)"


def _check_frame_count(count: int, points: int, size: int, source: str) -> None:
    """Refuse a header whose frame count cannot fit in the file, before allocating for it.

    A C3D frame takes at least 8 bytes per point (four 16-bit words), so ``count`` frames of
    ``points`` points need ``8 * count * points`` bytes.

    Args:
        count: the frames the header announces.
        points: points per frame.
        size: the file's size, bytes.
        source: the file name for the message.

    Raises:
        RecordingError: the frames cannot be in the file.
    """
    if count < 0 or 8 * count * max(points, 1) > size:
        raise RecordingError(
            f"{source}: the header announces {count} frames of {points} points, more than the "
            f"{size} bytes of the file can hold (cut short, or a damaged last-frame field)"
        )


def read_c3d(
    path: str | os.PathLike[str], length_unit: str | None = None, absolute_time: bool = True
) -> TrackerExport:
    """Read the 3D points of a C3D file (metres, ns, NaN = gap).

    Args:
        path: the file.
        length_unit: override ``POINT:UNITS`` ("m", "cm", "mm").
        absolute_time: unused (C3D has no absolute start); accepted for a common signature.

    Returns:
        A :class:`TrackerExport` whose notes state the units, gap convention and time base.

    Raises:
        RecordingError: the ``c3d`` package is missing (naming the extra), or the file is not a
            readable C3D.
    """
    try:
        import c3d  # type: ignore[import-untyped]
    except ImportError:
        raise RecordingError(f"reading C3D files needs the c3d package: {EXTRA}") from None
    source = str(path)
    try:
        handle = open_input(path, TABLE_BYTES)  # regular files only, bounded while reading
    except InputFileError as error:
        raise RecordingError(str(error)) from None
    with handle:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter(
                    "ignore"
                )  # the package warns about vendor-specific header quirks
                reader = c3d.Reader(handle)
                labels = [str(label).strip() for label in reader.point_labels]
                rate = float(reader.point_rate)
                first = int(reader.first_frame)
                count = int(reader.frame_count)
                units_parameter = reader.get("POINT:UNITS")
                units = units_parameter.string_value.strip() if units_parameter is not None else ""
                _check_frame_count(count, len(labels), os.fstat(handle.fileno()).st_size, source)
                frames = np.empty(count)
                positions = np.full((count, len(labels), 3), np.nan)
                row = -1
                for row, (frame, points, _) in enumerate(reader.read_frames(copy=False)):
                    if row >= count:
                        break
                    frames[row] = frame
                    seen = points[:, 3] >= 0
                    positions[row, seen] = points[seen, :3]
        except RecordingError:
            raise
        except Exception as error:  # the c3d package raises assorted types for a damaged file
            raise RecordingError(
                f"{source}: not a readable C3D file: {str(error).splitlines()[0][:120]}"
            ) from None
    if row + 1 < count:
        raise RecordingError(
            f"{source}: the header announces {count} frames but the file holds only {row + 1} "
            "(cut short, or a damaged last-frame field); nothing was read"
        )
    count = row + 1
    frames, positions = frames[:count], positions[:count]
    if not labels or count == 0:
        raise RecordingError(f"{source}: the C3D file has no 3D points")
    if length_unit is None and not units:
        raise RecordingError(f"{source}: no POINT:UNITS parameter; pass the unit (--length-unit)")
    if not (rate > 0 and math.isfinite(rate)):
        raise RecordingError(f"{source}: POINT:RATE {rate:g} is not a positive number")
    short, scale = length_scale(length_unit or units, source, "POINT:UNITS: ")
    positions *= scale
    check_plausible(positions, source, short)
    times = frame_times_ns(frames, rate, float(first), 0, source)
    check_increasing(times, None, source)
    notes = [f"lengths in {short} ({'given' if length_unit else 'POINT:UNITS'}), converted to m",
             "gaps: negative residual, read as lost",
             f"time from frame numbers at POINT:RATE {rate:g} Hz from the first frame {first}",
             "no absolute start in C3D: times are from the first frame"]
    return TrackerExport(TrackerLog(times, unique_names(labels), positions), "c3d", notes, False)

