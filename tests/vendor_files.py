"""Writers of tracker exports in each vendor's layout, as the vendors' documentation describes them
(tests only).

Each takes a :class:`TrackerLog` whose frames are at a constant rate from its first
timestamp (a simulation with no tracker jitter) and writes the vendor's file: its header
rows, its length unit, its gap convention and its time base. The readers under test must
recover the log.
"""

from __future__ import annotations

from datetime import datetime
from pathlib import Path

import numpy as np

from powerball_pin.measurement.logs import TrackerLog


def _frames(log: TrackerLog, rate_hz: float) -> np.ndarray:
    frames = (log.timestamps_ns - log.timestamps_ns[0]) * rate_hz / 1e9
    assert np.allclose(frames, np.round(frames), atol=1e-6), (
        "the log must be at a constant frame rate"
    )
    return np.round(frames).astype(int)


def _mm(value: float) -> str:
    return "" if np.isnan(value) else f"{value * 1e3:.6f}"


def write_motive(
    path: Path, log: TrackerLog, rate_hz: float, rigid_body: str | None = None
) -> None:
    """Motive CSV export (format 1.23): header line, blank, Type/Name/ID/property/axis rows, mm,
    blank = occluded.

    Each marker becomes a ``Marker`` column set named ``tool:<name>``; with ``rigid_body`` the first
    marker is also written as a ``Rigid Body`` (quaternion X, Y, Z, W, then position) and as a
    ``Rigid Body Marker`` filled in while occluded (which the reader must skip).
    """
    start = datetime.fromtimestamp(log.timestamps_ns[0] / 1e9)
    stamp = (
        start.strftime("%Y-%m-%d %I.%M.%S.")
        + f"{start.microsecond // 1000:03d} "
        + start.strftime("%p")
    )
    frames = _frames(log, rate_hz)
    meta = [
        "Format Version",
        "1.23",
        "Take Name",
        "powerball run",
        "Take Notes",
        "",
        "Capture Frame Rate",
        f"{rate_hz:.6f}",
        "Export Frame Rate",
        f"{rate_hz:.6f}",
        "Capture Start Time",
        stamp,
        "Capture Start Frame",
        "8123",
        "Total Frames in Take",
        str(len(log)),
        "Total Exported Frames",
        str(len(log)),
        "Rotation Type",
        "Quaternion",
        "Length Units",
        "Millimeters",
        "Coordinate Space",
        "Global",
    ]
    types, names, ids, props, axes = (
        ["", "Type"],
        ["", "Name"],
        ["", "ID"],
        ["", ""],
        ["Frame", "Time (Seconds)"],
    )
    columns: list = []
    if rigid_body is not None:
        types += ["Rigid Body"] * 8
        names += [rigid_body] * 8
        ids += ["1"] * 8
        props += ["Rotation"] * 4 + ["Position"] * 3 + ["Mean Marker Error"]
        axes += ["X", "Y", "Z", "W", "X", "Y", "Z", ""]
        columns.append(("rigid", 0))
        types += ["Rigid Body Marker"] * 3
        names += [f"{rigid_body}:Marker1"] * 3
        ids += ["1-1"] * 3
        props += ["Position"] * 3
        axes += ["X", "Y", "Z"]
        columns.append(("constraint", 0))
    for k, name in enumerate(log.marker_names):
        types += ["Marker"] * 3
        names += [f"tool:{name}"] * 3
        ids += [f"{100 + k}"] * 3
        props += ["Position"] * 3
        axes += ["X", "Y", "Z"]
        columns.append(("marker", k))
    lines = [
        ",".join(meta),
        "",
        ",".join(types),
        ",".join(names),
        ",".join(ids),
        ",".join(props),
        ",".join(axes),
    ]
    last = log.positions[0, 0].copy()
    for n, frame in enumerate(frames):
        row = [str(frame), f"{frame / rate_hz:.6f}"]
        for kind, k in columns:
            p = log.positions[n, k]
            if kind == "rigid":
                q = (
                    log.quaternions[n, k]
                    if log.quaternions is not None
                    else np.array([1.0, 0, 0, 0])
                )
                seen = np.all(np.isfinite(p))
                row += [f"{v:.6f}" for v in (q[1], q[2], q[3], q[0])] if seen else [""] * 4
                row += [_mm(v) for v in p] + (["0.000100"] if seen else [""])
            elif kind == "constraint":
                if np.all(np.isfinite(p)):
                    last = p
                row += [_mm(v) for v in last]
            else:
                row += [_mm(v) for v in p]
        lines.append(",".join(row))
    path.write_text("\n".join(lines) + "\n")


def write_vicon(path: Path, log: TrackerLog, rate_hz: int) -> None:
    """Nexus CSV: a Devices section first, then Trajectories (rate, names, Frame/Sub Frame/X/Y/Z, mm
    row)."""
    frames = _frames(log, rate_hz) + 1
    lines = [
        "Devices",
        str(rate_hz * 10),
        ",,Force Plate 1 - Force,,",
        "Frame,Sub Frame,Fx,Fy,Fz",
        ",,N,N,N",
    ]
    for frame in frames[:5]:
        lines += [f"{frame},{s},0.1,0.2,0.3" for s in range(10)]
    lines += ["", "Trajectories", str(rate_hz),
              ",," + ",".join(f"Robot:{name},," for name in log.marker_names),
              "Frame,Sub Frame," + ",".join(["X,Y,Z"] * len(log.marker_names)),
              ",," + ",".join(["mm,mm,mm"] * len(log.marker_names))]
    for n, frame in enumerate(frames):
        lines.append(f"{frame},0," + ",".join(_mm(v) for v in log.positions[n].reshape(-1)))
    lines += [
        "",
        "Model Outputs",
        str(rate_hz),
        ",,Robot:Angle,,",
        "Frame,Sub Frame,X,Y,Z",
        ",,deg,deg,deg",
        "1,0,1,2,3",
    ]
    path.write_text("\r\n".join(lines) + "\r\n")


def write_qualisys(path: Path, log: TrackerLog, rate_hz: float, with_frame: bool = True) -> None:
    """QTM 3D TSV: the header variables, MARKER_NAMES, optional Frame/Time columns, mm, gaps as
    0.000."""
    start = datetime.fromtimestamp(log.timestamps_ns[0] / 1e9)
    names = log.marker_names
    lines = [
        f"NO_OF_FRAMES\t{len(log)}",
        "NO_OF_CAMERAS\t8",
        f"NO_OF_MARKERS\t{len(names)}",
        f"FREQUENCY\t{rate_hz:g}",
        "NO_OF_ANALOG\t0",
        "ANALOG_FREQUENCY\t0",
        "DESCRIPTION\t--",
        f"TIME_STAMP\t{start.strftime('%Y-%m-%d, %H:%M:%S.')}"
        f"{start.microsecond // 1000:03d}\t1234.56789",
        "DATA_INCLUDED\t3D",
        "MARKER_NAMES\t" + "\t".join(names),
        "TRAJECTORY_TYPES\t" + "\t".join(["Measured"] * len(names)),
    ]
    if with_frame:
        lines.append("Frame\tTime\t" + "\t".join(f"{n} {a}" for n in names for a in "XYZ"))
    for n, frame in enumerate(_frames(log, rate_hz) + 1):
        values = np.nan_to_num(log.positions[n].reshape(-1), nan=0.0)
        cells = [f"{v * 1e3:.3f}" if v != 0 else "0.000" for v in values]
        prefix = [str(frame), f"{(frame - 1) / rate_hz:.5f}"] if with_frame else []
        lines.append("\t".join(prefix + cells) + "\t")
    path.write_text("\n".join(lines) + "\n")


def write_c3d(path: Path, log: TrackerLog, rate_hz: float) -> None:
    """C3D with float points in mm, a gap as residual -1 (written with the ``c3d`` package's
    Writer)."""
    import c3d

    writer = c3d.Writer(point_rate=rate_hz, point_units="mm  ")
    writer.set_point_labels(log.marker_names)
    frames = []
    for n in range(len(log)):
        points = np.zeros((len(log.marker_names), 5), dtype=np.float32)
        seen = log.visible[n]
        points[seen, :3] = log.positions[n, seen] * 1e3
        points[~seen, 3] = -1.0
        frames.append((points, np.zeros((0, 0), dtype=np.float32)))
    writer.add_frames(frames)
    with open(path, "wb") as handle:
        writer.write(handle)


def write_points(path: Path, log: TrackerLog) -> None:
    """Laser-tracker point list: ``pose,name,x,y,z`` in mm, one measured point per row; lost targets
    omitted."""
    lines = ["# laser tracker export", "pose,name,x,y,z"]
    for n in range(len(log)):
        for k, name in enumerate(log.marker_names):
            if log.visible[n, k]:
                x, y, z = log.positions[n, k] * 1e3
                lines.append(f"{n + 1},{name},{x:.6f},{y:.6f},{z:.6f}")
    path.write_text("\n".join(lines) + "\n")
