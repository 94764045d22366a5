"""Where the model is wrong, by how much, and whether the calibration fixed it: the calibration
view.

Drawn in the world (robot base) frame, metres, under the Meshcat node
``calibration`` (each a toggle in the viewer's scene tree):

* ``measured/<marker>``: the tracked positions as points coloured by the size
  of their error (``color_by``: to the calibrated prediction by default), on
  the colour scale shown in the legend;
* ``errors/nominal`` and ``errors/calibrated``: error vectors from each
  measured point towards the position the nominal fit and the calibrated
  model predict, magnified ``magnify`` times (default: a 1-2-5 factor that
  draws the geometric mean of the median nominal and calibrated errors at
  about 2.5 % of the scene, so both are visible), so errors of
  tenths of a millimetre are visible in a metre-sized scene; each drawn at most
  25 % of the scene long and all of a model's together at most 100 scene spans
  (thinned evenly beyond), so a large ``magnify`` does not bury the scene;
* ``nominal/<marker>`` and ``calibrated/<marker>``: the predicted tracks as
  lines, broken where the samples have a gap (see :func:`track_segments`);
* ``track_labels``: ``J2 moving`` (the joint(s) that moved) beside the
  calibrated track at the middle of the longest run of each set of moving
  joints (static poses: no tracks, no labels);
* ``axes/joint_<j>``: the joint axes found by Circle Point Analysis as rods,
  each labelled ``J<j>``;
* ``arm``: the calibrated arm, animated along the recorded joint trajectory;
* ``arm_deflected`` (when the calibrated model has joint compliance): a
  translucent copy at the configuration deflected under gravity, the
  deflection ``q_eff - q = -C g(q)`` (the torques of
  :attr:`~.calibration_data.CalibrationViewData.gravity_torques`) magnified
  ``deflection_magnify`` times
  (default: a 1-2-5 factor that moves the flange by up to about 12 % of the scene);
  the legend gives the factor, the largest true flange sag and the estimated
  Hayati betas;
* ``legend`` (:mod:`.calibration_legend`): both RMS errors (the numbers
  ``powerball calibrate`` prints, see :mod:`.calibration_data`), the
  magnification, the chosen terms (compliance, beta) with their values, the DH
  values changed beyond 3 sigma and the colour scale, placed beside the data on
  the screen, never over it (:mod:`.screen`); hidden nodes are not listed.

The input is :class:`~.calibration_data.CalibrationViewData` (see
:mod:`powerball_pin.visualization.calibration_files` for the directory
``powerball view calibration DIR`` reads).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..calibration.joint_motion import MotionRun, moving_joint_runs
from ..errors import VisualizationError
from ..model.dh_kinematics import joint_frame_transforms
from .arm import ArmVisual, hex_color
from .calibration_data import AxisLine, CalibrationViewData, view_data_from_result
from .calibration_legend import AXIS_RGB, CALIBRATED_RGB, DEFLECTED_RGB, NOMINAL_RGB, draw_legend
from .calibration_scales import (
    DEFLECTION_FRACTION,
    ERROR_SCALE_RGB,
    MAX_ANIMATION_FRAMES,
    MEDIAN_ERROR_FRACTION,
    animation_indices,
    error_colors,
    evenly_spaced,
    nice_factor,
    track_segments,
)
from .labels import add_label
from .screen import ScreenCamera, frame_points, ndc_box
from .stage import floor_grid, set_background, set_camera
from .static_html import RecordingWindow

__all__ = [
    "CALIBRATED_RGB",
    "ERROR_SCALE_RGB",
    "NOMINAL_RGB",
    "AxisLine",
    "CalibrationScene",
    "CalibrationViewData",
    "calibration_view",
    "draw_calibration",
    "error_colors",
    "nice_factor",
    "track_segments",
    "view_data_from_result",
]

ROOT = "calibration"
MAX_ERROR_VECTORS = 3000
"""Error vectors drawn per model at most (evenly spaced over the samples), to keep the page small.
"""
MAX_TRACK_POINTS = 1500
"""Samples per predicted track at most (evenly spaced; the track still breaks at every gap)."""
DATA_REGION = (-0.30, 0.96, -0.92, 0.90)
"""Where the data goes on the screen (NDC x_min, x_max, y_min, y_max); the legend goes left of it.
"""
VECTOR_CAP_FRACTION = 0.25
"""A magnified error vector is drawn at most this fraction of the scene's span long (its direction
kept; the legend counts the capped ones), so a large ``magnify`` stays readable."""
VECTOR_INK_SPANS = 100.0
"""Drawn error vectors per model add up to at most this many scene spans (evenly thinned beyond):
the default magnification stays below it; ``--magnify 200`` on a 1 mm error does not."""
MAX_TRACK_LABELS = 24
"""Joint labels on the predicted tracks at most (one per set of moving joints, the longest runs)."""
HIDE_WITH = {"arm": ("arm", "arm_deflected")}
"""Hiding a node hides these (the deflected arm is a copy of the arm)."""


@dataclass
class CalibrationScene:
    """What was drawn (for tests and the command's summary)."""

    measured_points: dict[str, int] = field(default_factory=dict)
    error_vectors: dict[str, int] = field(default_factory=dict)
    magnify: float = 1.0
    color_range_m: tuple[float, float] = (0.0, 0.0)
    track_pieces: int = 0
    axes: tuple[int, ...] = ()
    animation_frames: int = 0
    camera: ScreenCamera | None = None
    legend_ndc: tuple[float, float, float, float] | None = None
    data_ndc: tuple[float, float, float, float] | None = None
    legend_lines: list[str] = field(default_factory=list)
    deflection_magnify: float | None = None
    max_flange_sag_m: float | None = None
    deflected_arm: ArmVisual | None = None
    tracks_drawn: bool = False
    track_labels: list[str] = field(default_factory=list)
    capped_vectors: dict[str, int] = field(default_factory=dict)
    vector_cap_m: float = float("inf")
    hidden: tuple[str, ...] = ()

    @property
    def camera_target(self) -> NDArray[np.float64] | None:
        """The point the camera looks at (3,), m, or None."""
        return None if self.camera is None else self.camera.target

    @property
    def camera_position(self) -> NDArray[np.float64] | None:
        """Where the camera is (3,), m, or None."""
        return None if self.camera is None else self.camera.position


def _points(positions: NDArray[np.float64], colors: NDArray[np.float64], size: float):
    import meshcat.geometry as mg

    # PointsMaterial multiplies the vertex colours by its colour: white keeps them
    return mg.Points(mg.PointsGeometry(positions.T.astype(np.float32), colors.T.astype(np.float32)),
                     mg.PointsMaterial(size=size, color=0xFFFFFF))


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


def _check_options(magnify: float | None, error_min: float, color_by: str) -> None:
    if not (error_min >= 0 and np.isfinite(error_min)):
        raise VisualizationError(f"error threshold must be a finite length >= 0 m, got {error_min}")
    if magnify is not None and not (magnify > 0 and np.isfinite(magnify)):
        raise VisualizationError(
            f"error magnification must be a positive finite factor, got {magnify}"
        )
    if color_by not in ("calibrated", "nominal"):
        raise VisualizationError(f"color_by must be 'calibrated' or 'nominal', got {color_by!r}")


def draw_calibration(
    viewer,
    data: CalibrationViewData,
    magnify: float | None = None,
    error_min: float = 0.0,
    color_by: str = "calibrated",
    animate: bool = True,
    max_error_vectors: int = MAX_ERROR_VECTORS,
    deflection_magnify: float | None = None,
    hidden: Sequence[str] = (),
) -> CalibrationScene:
    """Draw ``data`` into ``viewer`` (see the module docstring).

    Args:
        viewer: the ``meshcat.Visualizer``.
        data: the calibration's samples and models (world frame).
        magnify: scale of the error vectors (None: a round factor from the errors' size).
        error_min: vectors shorter than this (before magnification) are not drawn, m.
        color_by: the error that colours the measured points, ``"calibrated"`` or
            ``"nominal"``.
        animate: add the animation of the arm along the samples.
        max_error_vectors: the most error vectors drawn per model (evenly thinned).
        deflection_magnify: scale of the drawn gravity deflection of a compliant arm (None: a
            round factor).
        hidden: nodes under ``calibration/`` to start hidden (a toggle in the viewer) and to leave
            out of the legend; ``arm`` hides the deflected arm too.

    Returns:
        What was drawn (counts, magnification, colour range, camera, legend).

    Raises:
        VisualizationError: a negative ``error_min``, a magnification that is not positive and
            finite, another ``color_by``.
    """
    _check_options(magnify, error_min, color_by)
    if deflection_magnify is not None and not (
        deflection_magnify > 0 and np.isfinite(deflection_magnify)
    ):
        raise VisualizationError(
            f"deflection magnification must be a positive finite factor, got {deflection_magnify}"
        )
    scene = CalibrationScene()
    root = viewer[ROOT]
    set_background(viewer)
    measured = data.measured_positions
    seen = data.seen
    predicted = {which: data.predicted_positions(which) for which in ("nominal", "calibrated")}
    sizes = {which: np.linalg.norm(measured - predicted[which], axis=2) for which in predicted}
    scale = max(0.3, float(np.sum(np.abs(data.calibrated.dh_table()[:, 1:3]))))
    extent = [predicted["calibrated"].reshape(-1, 3), measured[seen]]
    span = float(np.max(np.ptp(np.vstack(extent), axis=0)))
    medians = {
        which: float(np.median(sizes[which][seen])) if seen.any() else 0.0 for which in sizes
    }
    if magnify is None:
        typical = math.sqrt(max(medians["nominal"], 1e-9) * max(medians["calibrated"], 1e-9))
        magnify = nice_factor(MEDIAN_ERROR_FRACTION * max(span, 0.5 * scale) / typical)
    scene.magnify = magnify

    colour_sizes = sizes[color_by][seen]
    high = float(np.percentile(colour_sizes, 95)) if colour_sizes.size else 1e-3
    scene.color_range_m = (0.0, high)
    _draw_points_and_tracks(root, data, scene, predicted, sizes[color_by], high, span, scale)
    extent += _draw_error_vectors(root, data, scene, predicted, sizes, error_min,
                                  max_error_vectors, span)
    half_length = 0.18 * scale
    extent += _draw_axes(root["axes"], data, half_length, scale)
    scene.axes = tuple(axis.joint for axis in data.axes)
    extent += _draw_arms(viewer, data, scene, deflection_magnify, span, scale, animate)

    points = np.vstack([*extent, data.calibrated.transform_base_to_world[None, :3, 3]])
    camera = frame_points(points, [0.55, -1.0, 0.45], DATA_REGION)
    scene.camera = camera
    scene.data_ndc = ndc_box(camera.ndc(points))
    _axis_labels(root["axes"], data.axes, half_length, camera)
    _track_labels(root["track_labels"], data, predicted["calibrated"], scene, camera)
    scene.hidden = tuple(dict.fromkeys(n for name in hidden for n in HIDE_WITH.get(name, (name,))))
    draw_legend(root["legend"], data, scene, medians, color_by, scene.hidden)
    low, high_corner = points.min(axis=0), points.max(axis=0)
    floor_grid(root["floor"], low - 0.1 * span, high_corner + 0.1 * span)
    set_camera(viewer, camera.target, camera.position)
    for name in scene.hidden:
        root[name].set_property("visible", False)
    return scene


def _track_labels(node, data: CalibrationViewData, track: NDArray[np.float64],
                  scene: CalibrationScene, camera: ScreenCamera) -> None:
    """``J2 moving`` (the joint(s) that moved, :func:`.joint_motion.moving_joint_runs`) beside
    the calibrated track of the first seen marker, at the middle of the longest run of
    each set of joints (:data:`MAX_TRACK_LABELS` at most), about 20 px tall; none without drawn
    tracks."""
    if not scene.tracks_drawn:
        return
    longest: dict[str, MotionRun] = {}  # one label per set of joints, on its longest run
    for run in sorted(moving_joint_runs(data.q), key=lambda run: run.start - run.stop):
        longest.setdefault(run.label, run)
    runs = sorted(list(longest.values())[:MAX_TRACK_LABELS], key=lambda run: run.start)
    _, metres_y = camera.metres_per_ndc()
    up = np.array([0.0, 0.0, 0.06 * metres_y])
    for k, run in enumerate(runs):
        middle = (run.start + run.stop) // 2
        seen = np.flatnonzero(np.isfinite(track[middle, :, 0]))
        if not seen.size:
            continue
        anchor = track[middle, seen[0]] + up
        add_label(node[f"run_{k}"], [f"{run.label} moving"], anchor,
                  anchor + (camera.position - camera.target), height=0.055 * metres_y,
                  text_rgb=(0.15, 0.15, 0.2), border_rgb=CALIBRATED_RGB)
        scene.track_labels.append(run.label)


def _draw_points_and_tracks(
    root,
    data: CalibrationViewData,
    scene: CalibrationScene,
    predicted: dict[str, NDArray[np.float64]],
    colour_sizes: NDArray[np.float64],
    high: float,
    span: float,
    scale: float,
) -> None:
    """The measured points of each marker coloured by their error (m, 0 to ``high``) and the
    predicted tracks of both models, broken at the gaps of the samples."""
    measured, seen = data.measured_positions, data.seen
    # dense tracks: small points; a few static poses: larger ones, so their colour (the error) reads
    point_size = float(
        np.clip(0.5 * span / math.sqrt(max(int(seen.sum()), 1)), 0.005 * scale, 0.02 * scale)
    )
    for k, name in enumerate(data.marker_names):
        if seen[:, k].any():
            colors = error_colors(colour_sizes[seen[:, k], k], high)
            root["measured"][name].set_object(_points(measured[seen[:, k], k], colors, point_size))
        scene.measured_points[name] = int(seen[:, k].sum())
        for which in ("nominal", "calibrated"):
            joined = track_segments(predicted[which][:, k], data.timestamps_ns)
            scene.track_pieces += int(np.sum(~joined)) + 1
            scene.tracks_drawn |= bool(joined.any())
            # a smooth track needs fewer points
            kept = evenly_spaced(data.sample_count, MAX_TRACK_POINTS)
            breaks = np.r_[0, np.cumsum(~joined)]
            joined = breaks[kept[1:]] == breaks[kept[:-1]]  # no break between two kept samples
            track = predicted[which][kept, k]
            if joined.any():
                rgb = NOMINAL_RGB if which == "nominal" else CALIBRATED_RGB
                root[which][name].set_object(_segments(track[:-1][joined], track[1:][joined], rgb))


def _draw_error_vectors(
    root,
    data: CalibrationViewData,
    scene: CalibrationScene,
    predicted: dict[str, NDArray[np.float64]],
    sizes: dict[str, NDArray[np.float64]],
    error_min: float,
    max_error_vectors: int,
    span: float,
) -> list[NDArray[np.float64]]:
    """Magnified error vectors from each measured point to each model's prediction (at most
    ``max_error_vectors`` per model, none shorter than ``error_min`` m, each at most
    :data:`VECTOR_CAP_FRACTION` of ``span`` long, thinned to :data:`VECTOR_INK_SPANS`); returns
    their ends."""
    measured = data.measured_positions
    cap = VECTOR_CAP_FRACTION * span
    scene.vector_cap_m = cap
    rows, markers = np.nonzero(data.seen)
    ends_drawn = []
    for which, rgb in (("nominal", NOMINAL_RGB), ("calibrated", CALIBRATED_RGB)):
        keep = sizes[which][rows, markers] >= error_min
        chosen = evenly_spaced(int(keep.sum()), max_error_vectors)
        size = sizes[which][rows[keep][chosen], markers[keep][chosen]]
        lengths = np.minimum(scene.magnify * size, cap)
        if lengths.sum() > VECTOR_INK_SPANS * span:  # thin evenly to the ink budget
            chosen = chosen[evenly_spaced(chosen.size, max(1, int(
                chosen.size * VECTOR_INK_SPANS * span / lengths.sum())))]
        n, k = rows[keep][chosen], markers[keep][chosen]
        scene.error_vectors[which] = int(chosen.size)
        scene.capped_vectors[which] = 0
        if chosen.size:
            starts = measured[n, k]
            steps = scene.magnify * (predicted[which][n, k] - starts)
            length = np.linalg.norm(steps, axis=1)
            over = length > cap
            steps[over] *= (cap / length[over])[:, None]
            scene.capped_vectors[which] = int(over.sum())
            ends = starts + steps
            root["errors"][which].set_object(_segments(starts, ends, rgb))
            ends_drawn.append(ends)
    return ends_drawn


def _draw_axes(
    node, data: CalibrationViewData, half_length: float, scale: float
) -> list[NDArray[np.float64]]:
    """The CPA joint axes as cylinders ``2 half_length`` m long; returns their end points."""
    import meshcat.geometry as mg

    ends = []
    for axis in data.axes:
        start, end = (
            axis.point - half_length * axis.direction,
            axis.point + half_length * axis.direction,
        )
        cylinder = node[f"joint_{axis.joint}"]
        cylinder.set_object(mg.Cylinder(2 * half_length, 0.004 * scale),
                            mg.MeshLambertMaterial(color=hex_color(AXIS_RGB), opacity=0.8))
        cylinder.set_transform(_cylinder_along(start, end))
        ends.append(np.array([start, end]))
    return ends


def _draw_arms(
    viewer,
    data: CalibrationViewData,
    scene: CalibrationScene,
    deflection_magnify: float | None,
    span: float,
    scale: float,
    animate: bool,
) -> list[NDArray[np.float64]]:
    """The calibrated arm (and the magnified deflected one of a compliant arm), animated along
    the samples; returns the joint origins they pass through."""
    import meshcat.animation

    arm = ArmVisual(viewer, data.calibrated, f"{ROOT}/arm", None)
    arm.display(data.q[0])
    origins = [_joint_origins(data, data.q)]
    deflected = _deflected_arm(viewer, data, scene, deflection_magnify, span, scale)
    if deflected is not None:
        origins.append(_joint_origins(data, deflected))
    # two animated arms: half the key frames each, so the page stays the same size
    indices, fps = animation_indices(data.sample_count, data.timestamps_ns,
                                      MAX_ANIMATION_FRAMES // (1 if deflected is None else 2))
    if animate and data.sample_count > 1:
        animation = meshcat.animation.Animation(default_framerate=fps)
        arm.animation_frames(animation, data.q[indices])
        if deflected is not None and scene.deflected_arm is not None:
            scene.deflected_arm.animation_frames(animation, deflected[indices])
        viewer.set_animation(animation, play=True, repetitions=1000)
        scene.animation_frames = int(indices.size)
    return origins


def _joint_origins(data: CalibrationViewData, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """The joint frame origins (M, 3), m, of the calibrated arm at 80 of the configurations."""
    frames = joint_frame_transforms(data.calibrated, q[evenly_spaced(data.sample_count, 80)])
    return np.asarray(frames[:, :, :3, 3].reshape(-1, 3))


def _deflected_arm(
    viewer,
    data: CalibrationViewData,
    scene: CalibrationScene,
    magnify: float | None,
    span: float,
    scale: float,
) -> NDArray[np.float64] | None:
    """Draw the translucent deflected arm of a compliant calibrated model; returns its (N, 6)
    configurations."""
    model = data.calibrated
    if not np.any(model.compliances()):
        return None
    deflection = (
        -model.compliances() * data.gravity_torques
    )  # -C g(q), rad (the calibration's torques)
    flange = joint_frame_transforms(model, data.q)[:, -1, :3, 3]
    sagged = joint_frame_transforms(model, data.q + deflection)[:, -1, :3, 3]
    sag = float(np.max(np.linalg.norm(sagged - flange, axis=1)))
    if magnify is None:
        magnify = nice_factor(DEFLECTION_FRACTION * max(span, 0.5 * scale) / max(sag, 1e-12))
    scene.deflection_magnify, scene.max_flange_sag_m = magnify, sag
    configurations = data.q + magnify * deflection
    scene.deflected_arm = ArmVisual(viewer, model, f"{ROOT}/arm_deflected", (*DEFLECTED_RGB, 0.45))
    scene.deflected_arm.display(configurations[0])
    return configurations


def _axis_labels(node, axes: Sequence[AxisLine], half_length: float, camera: ScreenCamera) -> None:
    """``J<j>`` beside the upper end of each CPA rod, about 24 px tall on the reference screen."""
    _, metres_y = camera.metres_per_ndc()
    for axis in axes:
        direction = axis.direction if axis.direction[2] >= 0 else -axis.direction
        end = axis.point + 1.12 * half_length * direction
        add_label(
            node[f"label_{axis.joint}"],
            [f"J{axis.joint}"],
            end,
            end + (camera.position - camera.target),
            height=0.07 * metres_y,
            text_rgb=AXIS_RGB,
            border_rgb=AXIS_RGB,
        )


def calibration_view(data: CalibrationViewData, viewer=None, **options):
    """Draw ``data`` into ``viewer`` (default: a new :class:`RecordingWindow`).

    Args:
        data: the calibration's samples and models.
        viewer: a ``meshcat.Visualizer``, or None for a recording (static HTML).
        options: the keywords of :func:`draw_calibration`.

    Returns:
        ``(viewer, scene)``.

    Raises:
        VisualizationError: as :func:`draw_calibration`.
    """
    if viewer is None:
        viewer = RecordingWindow().visualizer()
    return viewer, draw_calibration(viewer, data, **options)
