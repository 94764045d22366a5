"""Measured marker tracks against the tracks the nominal and the calibrated models predict.

Drawn in the world (robot base) frame, metres, under the Meshcat node
``calibration``:

* ``measured/<marker>``: the tracked positions as points;
* ``nominal/<marker>`` and ``calibrated/<marker>``: the predicted tracks
  ``T_flange_to_world(q_n; DH) m_k`` (eq. 6.16 without the camera) as lines;
* ``residuals``: ``measured - calibrated prediction`` as segments from the
  prediction, for the samples whose error is above ``residual_threshold``
  (optionally magnified by ``residual_scale``);
* ``axes/joint_<j>``: the joint axes found by Circle Point Analysis as thin cylinders;
* ``arm``: the calibrated arm, animated along the recorded joint trajectory.

The input is :class:`CalibrationViewData` (plain arrays and two models, see
:mod:`powerball_pin.visualization.calibration_files` for the directory
format ``powerball view calibration DIR`` reads).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..calibration.observations import checked_timestamps
from ..errors import VisualizationError
from ..model.dh_kinematics import joint_frame_transforms
from ..model.robot_model import RobotModel
from .arm import ArmVisual, hex_color
from .labels import add_label
from .stage import floor_grid, set_background, set_camera
from .static_html import RecordingWindow

MEASURED_RGB = (0.05, 0.05, 0.08)
NOMINAL_RGB = (0.90, 0.16, 0.10)
CALIBRATED_RGB = (0.10, 0.45, 0.95)
RESIDUAL_RGB = (0.85, 0.05, 0.85)
AXIS_RGB = (0.45, 0.15, 0.70)
ROOT = "calibration"
MAX_ANIMATION_FRAMES = 600
ANIMATION_FPS = 30


@dataclass(frozen=True)
class AxisLine:
    """A joint axis as a line in the world frame: ``point + s direction`` (metres, unit direction)."""

    joint: int  # 1-based joint number
    point: NDArray[np.float64]
    direction: NDArray[np.float64]

    def __post_init__(self) -> None:
        point = np.asarray(self.point, dtype=float).reshape(-1)
        direction = np.asarray(self.direction, dtype=float).reshape(-1)
        if point.shape != (3,) or direction.shape != (3,):
            raise VisualizationError(f"axis of joint {self.joint}: point and direction must have 3 components")
        norm = float(np.linalg.norm(direction))
        if not (np.all(np.isfinite(point)) and np.isfinite(norm) and norm > 1e-12):
            raise VisualizationError(f"axis of joint {self.joint}: point must be finite and direction non-zero")
        object.__setattr__(self, "point", point)
        object.__setattr__(self, "direction", direction / norm)


@dataclass(frozen=True)
class CalibrationViewData:
    """What the calibration view draws (SI units, positions in the world frame).

    ``q`` (N, 6) rad; ``measured_positions`` (N, K, 3) m, NaN where a marker
    was lost; ``marker_names`` (K); ``marker_offsets`` (K, 3) marker positions
    in the flange frame for the calibrated model, ``nominal_marker_offsets``
    the same for the nominal model (default: ``marker_offsets``);
    ``axes`` the CPA axis lines; ``timestamps_ns`` (N,) optional.
    """

    calibrated: RobotModel
    nominal: RobotModel
    q: NDArray[np.float64]
    measured_positions: NDArray[np.float64]
    marker_names: tuple[str, ...]
    marker_offsets: NDArray[np.float64]
    nominal_marker_offsets: NDArray[np.float64] | None = None
    axes: tuple[AxisLine, ...] = ()
    timestamps_ns: NDArray[np.int64] | None = None

    def __post_init__(self) -> None:
        q = np.asarray(self.q, dtype=float)
        positions = np.asarray(self.measured_positions, dtype=float)
        names = tuple(str(n) for n in self.marker_names)
        if q.ndim != 2 or q.shape[1] != self.calibrated.dof or q.shape[0] == 0:
            raise VisualizationError(f"q must have shape (N, {self.calibrated.dof}) with N > 0, got {q.shape}")
        if not np.all(np.isfinite(q)):
            row = int(np.flatnonzero(~np.all(np.isfinite(q), axis=1))[0])
            raise VisualizationError(f"q contains NaN or infinite joint angles (sample {row})")
        if positions.ndim == 2:
            positions = positions[:, None, :]
        if positions.shape != (q.shape[0], len(names), 3):
            raise VisualizationError(f"measured positions must have shape ({q.shape[0]}, {len(names)}, 3) for "
                             f"{q.shape[0]} samples and {len(names)} markers, got {positions.shape}")
        if np.any(np.isinf(positions)):
            raise VisualizationError("measured positions contain infinite values (use NaN for a lost marker)")
        offsets = self._offsets(self.marker_offsets, len(names), "marker_offsets")
        nominal = (offsets if self.nominal_marker_offsets is None
                   else self._offsets(self.nominal_marker_offsets, len(names), "nominal_marker_offsets"))
        if self.calibrated.dof != self.nominal.dof:
            raise VisualizationError(f"the calibrated model has {self.calibrated.dof} joints, the nominal {self.nominal.dof}")
        stamps = checked_timestamps(self.timestamps_ns, q.shape[0])
        for name, value in (("q", q), ("measured_positions", positions), ("marker_names", names),
                            ("marker_offsets", offsets), ("nominal_marker_offsets", nominal),
                            ("axes", tuple(self.axes)), ("timestamps_ns", stamps)):
            object.__setattr__(self, name, value)

    @staticmethod
    def _offsets(value: ArrayLike, count: int, what: str) -> NDArray[np.float64]:
        offsets = np.asarray(value, dtype=float)
        if offsets.shape != (count, 3) or not np.all(np.isfinite(offsets)):
            raise VisualizationError(f"{what} must be {count} finite (x, y, z) rows in metres, got shape {offsets.shape}")
        return offsets

    @property
    def sample_count(self) -> int:
        return self.q.shape[0]

    def predicted_positions(self, which: str = "calibrated") -> NDArray[np.float64]:
        """World marker positions (N, K, 3) predicted by the ``"calibrated"`` or ``"nominal"`` model."""
        if which == "calibrated":
            model, offsets = self.calibrated, self.marker_offsets
        elif which == "nominal":
            model, offsets = self.nominal, self.nominal_marker_offsets
        else:
            raise VisualizationError(f"which must be 'calibrated' or 'nominal', got {which!r}")
        flange = joint_frame_transforms(model, self.q)[:, -1]
        return np.einsum("nij,kj->nki", flange[:, :3, :3], offsets) + flange[:, None, :3, 3]

    def residuals(self, which: str = "calibrated") -> NDArray[np.float64]:
        """``measured - predicted`` (N, K, 3), NaN where the marker was lost."""
        return self.measured_positions - self.predicted_positions(which)

    def rms_error(self, which: str = "calibrated") -> float:
        """RMS position error (m) over the seen markers."""
        norms = np.linalg.norm(self.residuals(which), axis=2)
        norms = norms[np.isfinite(norms)]
        return float(np.sqrt(np.mean(norms**2))) if norms.size else float("nan")


@dataclass
class CalibrationScene:
    """Counts of what was drawn (for tests and the command's summary)."""

    measured_points: dict[str, int] = field(default_factory=dict)
    residual_count: int = 0
    axes: tuple[int, ...] = ()
    animation_frames: int = 0
    camera_target: NDArray[np.float64] | None = None
    camera_position: NDArray[np.float64] | None = None


def _points(positions: NDArray[np.float64], rgb: Sequence[float], size: float):
    import meshcat.geometry as mg

    colors = np.tile(np.asarray(rgb, dtype=np.float32)[:, None], (1, positions.shape[0]))
    return mg.Points(mg.PointsGeometry(positions.T.astype(np.float32), colors),
                     mg.PointsMaterial(size=size, color=hex_color(rgb)))


def _line(positions: NDArray[np.float64], rgb: Sequence[float]):
    import meshcat.geometry as mg

    return mg.Line(mg.PointsGeometry(positions.T.astype(np.float32)), mg.LineBasicMaterial(color=hex_color(rgb)))


def _segments(starts: NDArray[np.float64], ends: NDArray[np.float64], rgb: Sequence[float]):
    import meshcat.geometry as mg

    vertices = np.empty((2 * starts.shape[0], 3))
    vertices[0::2], vertices[1::2] = starts, ends
    return mg.LineSegments(mg.PointsGeometry(vertices.T.astype(np.float32)),
                           mg.LineBasicMaterial(color=hex_color(rgb)))


def _cylinder_along(start: NDArray[np.float64], end: NDArray[np.float64]) -> NDArray[np.float64]:
    """Pose of a Meshcat cylinder (along its local y) from ``start`` to ``end``."""
    axis = end - start
    y = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(y[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(y, helper)
    x /= np.linalg.norm(x)
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([x, y, np.cross(x, y)])
    pose[:3, 3] = 0.5 * (start + end)
    return pose


def _animation_indices(count: int, timestamps_ns: NDArray[np.int64] | None) -> tuple[NDArray[np.intp], float]:
    """Samples to key-frame and the frame rate that plays them at recorded speed (30 fps if unknown)."""
    indices = np.arange(count)
    if count > MAX_ANIMATION_FRAMES:
        indices = np.unique(np.linspace(0, count - 1, MAX_ANIMATION_FRAMES).round().astype(np.intp))
    fps = float(ANIMATION_FPS)
    if timestamps_ns is not None and count > 1:
        duration = float(timestamps_ns[-1] - timestamps_ns[0]) * 1e-9
        if duration > 0:
            fps = max(1.0, (indices.size - 1) / duration)
    return indices, fps


def draw_calibration(viewer, data: CalibrationViewData, residual_threshold: float = 0.001,
                     residual_scale: float = 1.0, animate: bool = True) -> CalibrationScene:
    """Draw ``data`` into ``viewer``; residuals at least ``residual_threshold`` metres are drawn
    ``residual_scale`` times their size. Returns what was drawn."""
    import meshcat.animation

    if not residual_threshold >= 0 or not np.isfinite(residual_threshold):
        raise VisualizationError(f"residual threshold must be a finite length >= 0 m, got {residual_threshold}")
    if not residual_scale > 0 or not np.isfinite(residual_scale):
        raise VisualizationError(f"residual scale must be a positive finite factor, got {residual_scale}")
    scene = CalibrationScene()
    root = viewer[ROOT]
    set_background(viewer)
    nominal = data.predicted_positions("nominal")
    calibrated = data.predicted_positions("calibrated")
    measured = data.measured_positions
    seen = np.all(np.isfinite(measured), axis=2)
    extent_points = [calibrated.reshape(-1, 3), measured[seen]]
    scale = max(0.3, float(np.sum(np.abs(data.calibrated.dh_table()[:, 1:3]))))

    for k, name in enumerate(data.marker_names):
        if seen[:, k].any():
            root["measured"][name].set_object(_points(measured[seen[:, k], k], MEASURED_RGB, 0.006 * scale))
        scene.measured_points[name] = int(seen[:, k].sum())
        root["nominal"][name].set_object(_line(nominal[:, k], NOMINAL_RGB))
        root["calibrated"][name].set_object(_line(calibrated[:, k], CALIBRATED_RGB))

    residuals = measured - calibrated
    size = np.linalg.norm(residuals, axis=2)
    big = seen & (size >= residual_threshold)
    scene.residual_count = int(big.sum())
    if scene.residual_count:
        starts = calibrated[big]
        root["residuals"].set_object(_segments(starts, starts + residual_scale * residuals[big], RESIDUAL_RGB))

    import meshcat.geometry as mg

    half_length = 0.18 * scale
    for axis in data.axes:
        start, end = axis.point - half_length * axis.direction, axis.point + half_length * axis.direction
        node = root["axes"][f"joint_{axis.joint}"]
        node.set_object(mg.Cylinder(2 * half_length, 0.004 * scale),
                        mg.MeshLambertMaterial(color=hex_color(AXIS_RGB), opacity=0.8))
        node.set_transform(_cylinder_along(start, end))
        extent_points.append(np.array([axis.point]))
    scene.axes = tuple(axis.joint for axis in data.axes)

    arm = ArmVisual(viewer, data.calibrated, f"{ROOT}/arm", None)
    arm.display(data.q[0])
    if animate and data.sample_count > 1:
        indices, fps = _animation_indices(data.sample_count, data.timestamps_ns)
        animation = meshcat.animation.Animation(default_framerate=fps)
        arm.animation_frames(animation, data.q[indices])
        viewer.set_animation(animation, play=True, repetitions=1000)
        scene.animation_frames = int(indices.size)

    points = np.vstack([*extent_points, data.calibrated.transform_base_to_world[None, :3, 3]])
    low, high = points.min(axis=0), points.max(axis=0)
    span = float(max(np.max(high - low), 0.5 * scale))
    scene.camera_target = 0.5 * (low + high)
    scene.camera_position = scene.camera_target + np.array([0.55, -1.0, 0.4]) * 1.0 * span
    legend = [
        "calibration: measured vs predicted marker tracks",
        f"dark points: measured ({int(seen.sum())} positions, {len(data.marker_names)} markers)",
        f"red line: nominal DH, calibrated camera and markers (RMS {1e3 * data.rms_error('nominal'):.2f} mm)",
        f"blue line: calibrated model (RMS {1e3 * data.rms_error('calibrated'):.2f} mm)",
        f"magenta: {scene.residual_count} residuals >= {1e3 * residual_threshold:g} mm"
        + (f" (x{residual_scale:g})" if residual_scale != 1 else ""),
        f"purple: CPA joint axes {', '.join(str(j) for j in scene.axes)}" if scene.axes else "no CPA axes",
    ]
    forward = scene.camera_target - scene.camera_position
    screen_right = np.cross(forward, [0.0, 0.0, 1.0])
    screen_right /= np.linalg.norm(screen_right)
    # above the scene, a little left of centre on screen, so it stays in view
    legend_position = scene.camera_target - 0.3 * span * screen_right
    legend_position[2] = high[2] + 0.12 * span
    add_label(root["legend"], legend, legend_position,
              legend_position + scene.camera_position - scene.camera_target, height=0.32 * span,
              border_rgb=(0.3, 0.3, 0.35))
    floor_grid(root["floor"], low - 0.15 * span, high + 0.15 * span)
    set_camera(viewer, scene.camera_target, scene.camera_position)
    return scene


def calibration_view(data: CalibrationViewData, viewer=None, **options):
    """Draw ``data`` into ``viewer`` (default: a new :class:`RecordingWindow`); returns ``(viewer, scene)``."""
    if viewer is None:
        viewer = RecordingWindow().visualizer()
    return viewer, draw_calibration(viewer, data, **options)
