"""The poses of a measurement campaign in one scene (``powerball view plan``).

Every planned pose is drawn as a translucent arm (one colour per pose along a hue wheel, in run
order) under its own Meshcat node ``plan/pose_<n>`` (a toggle per pose), with its number on a card
above the flange and its markers as small spheres. The tracker, when the plan has one, is a dark
box with its view cone drawn as a translucent cone from the tracker along its optical axis, out to
the farthest marker; the workspace box, when given, is a wireframe. The camera frames the arms and
the tracker. This module takes plain arrays (SI units, world frame), so it needs nothing from
:mod:`powerball_pin.planning` (the CLI reads the plan and passes them).
"""

from __future__ import annotations

import colorsys
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..model.dh_kinematics import forward_kinematics_dh, positions_dh
from ..model.kinematics import Kinematics
from ..model.robot_model import RobotModel
from .arm import ArmVisual, hex_color
from .labels import add_label, facing_transform, label_png, png_card
from .screen import frame_points
from .stage import floor_grid, set_background, set_camera

ROOT = "plan"
ARM_OPACITY = 0.28
VIEW_DIRECTION = (0.9, -1.0, 0.8)
TRACKER_RGB = (0.15, 0.15, 0.18)
CONE_RGB = (0.95, 0.75, 0.1)
BOX_RGB = (0.3, 0.45, 0.8)


@dataclass
class PlanScene:
    """What :func:`draw_plan` drew: the scene paths of the poses, whether a tracker and a box were
    drawn, and the camera target and position (m)."""

    pose_paths: list[str] = field(default_factory=list)
    tracker: bool = False
    workspace: bool = False
    camera_target: NDArray[np.float64] | None = None
    camera_position: NDArray[np.float64] | None = None


def pose_color(index: int, count: int) -> tuple[float, float, float]:
    """The colour of pose ``index`` of ``count``: evenly spaced hues, RGB in [0, 1].

    Args:
        index: 0-based pose.
        count: number of poses.

    Returns:
        RGB.
    """
    return colorsys.hsv_to_rgb((index / max(count, 1)) * 0.85, 0.75, 0.8)


def _look_along(position: NDArray[np.float64], axis: NDArray[np.float64], length: float,
                ) -> NDArray[np.float64]:
    """Pose of a three.js cylinder (its axis +y, centred) from ``position`` along ``axis``."""
    y = axis / np.linalg.norm(axis)
    helper = np.array([0.0, 0.0, 1.0]) if abs(y[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(y, helper)
    x /= np.linalg.norm(x)
    transform = np.eye(4)
    transform[:3, :3] = np.column_stack([x, y, np.cross(x, y)])
    transform[:3, 3] = position + 0.5 * length * y
    return transform


def draw_plan(viewer, model: RobotModel, poses: ArrayLike, marker_offsets: ArrayLike,
              tracker_position: ArrayLike | None = None, tracker_look_at: ArrayLike | None = None,
              cone_half_angle: float | None = None, workspace: ArrayLike | None = None,
              ) -> PlanScene:
    """Draw the planned poses (see the module docstring).

    Args:
        viewer: the ``meshcat.Visualizer``.
        model: the robot.
        poses: (N, 6) joint angles, rad, in run order.
        marker_offsets: (K, 3) markers in the flange frame, m.
        tracker_position: (3,) the tracker in the world, m, or None.
        tracker_look_at: (3,) the point it looks at, m (with the position).
        cone_half_angle: its view-cone half-angle, rad (with the position).
        workspace: (6,) box x_min, y_min, z_min, x_max, y_max, z_max (m), or None.

    Returns:
        The :class:`PlanScene`.
    """
    import meshcat.geometry as mg

    poses = np.atleast_2d(np.asarray(poses, dtype=float))
    offsets = np.asarray(marker_offsets, dtype=float).reshape(-1, 3)
    kinematics = Kinematics(model)
    scene = PlanScene()
    flanges = forward_kinematics_dh(model, poses)[:, :3, 3]
    markers = np.stack([positions_dh(model, poses, m) for m in offsets], axis=1)
    content = [flanges, markers.reshape(-1, 3), model.transform_base_to_world[None, :3, 3]]
    if tracker_position is not None:
        content.append(np.asarray(tracker_position, dtype=float)[None])
    points = np.vstack(content)
    reach = float(np.ptp(points, axis=0).max())
    camera = frame_points(points, _view_direction(flanges, tracker_position),
                          (-0.9, 0.9, -0.8, 0.85))
    toward = camera.position
    sphere = mg.Sphere(max(0.006, 0.008 * reach))
    for n, q in enumerate(poses):
        rgb = pose_color(n, poses.shape[0])
        path = f"{ROOT}/pose_{n + 1}"
        ArmVisual(viewer, kinematics, root=path, color=(*rgb, ARM_OPACITY)).display(q)
        for k, point in enumerate(markers[n]):
            node = viewer[f"{path}/marker_{k + 1}"]
            node.set_object(sphere, mg.MeshLambertMaterial(color=hex_color(rgb)))
            node.set_transform(_translation(point))
        add_label(viewer[f"{path}/number"], [str(n + 1)], flanges[n] + [0.0, 0.0, 0.06 * reach],
                  toward, height=0.05 * reach, text_rgb=rgb, background_alpha=0.85)
        scene.pose_paths.append(path)
    if tracker_position is not None and tracker_look_at is not None and cone_half_angle:
        _draw_tracker(viewer, np.asarray(tracker_position, dtype=float),
                      np.asarray(tracker_look_at, dtype=float), cone_half_angle, markers, reach)
        scene.tracker = True
    if workspace is not None:
        box = np.asarray(workspace, dtype=float)
        node = viewer[f"{ROOT}/workspace"]
        node.set_object(mg.Box((box[3:] - box[:3]).tolist()),
                        mg.MeshLambertMaterial(color=hex_color(BOX_RGB), wireframe=True))
        node.set_transform(_translation(0.5 * (box[:3] + box[3:])))
        scene.workspace = True
    legend = [f"{poses.shape[0]} planned poses (numbers: run order)",
              "spheres: markers" + ("; yellow cone: tracker view" if scene.tracker else "")
              + ("; blue wireframe: workspace box" if scene.workspace else "")]
    png, width_px, height_px = label_png(legend, background_alpha=1.0,
                                         border_rgb=(0.3, 0.3, 0.35))
    anchor = np.array([camera.target[0], camera.target[1], points[:, 2].min() - 0.05 * reach])
    viewer[f"{ROOT}/legend"].set_object(png_card(png, width_px, height_px, 0.06 * reach,
                                                 depth_test=False))
    viewer[f"{ROOT}/legend"].set_transform(facing_transform(anchor, anchor + toward
                                                            - camera.target))
    low, high = points.min(axis=0) - 0.2 * reach, points.max(axis=0) + 0.2 * reach
    floor_grid(viewer[f"{ROOT}/floor"], low, high)
    set_background(viewer)
    set_camera(viewer, camera.target, camera.position)
    scene.camera_target, scene.camera_position = camera.target, camera.position
    return scene


def _view_direction(flanges: NDArray[np.float64], tracker_position: ArrayLike | None,
                    ) -> NDArray[np.float64]:
    """From the scene toward the camera: :data:`VIEW_DIRECTION`, or with a tracker from the side
    of the line tracker-arms (so both are in view, neither hides the other)."""
    if tracker_position is None:
        return np.asarray(VIEW_DIRECTION, dtype=float)
    line = np.asarray(tracker_position, dtype=float) - flanges.mean(axis=0)
    line[2] = 0.0
    if np.linalg.norm(line) < 1e-6:
        return np.asarray(VIEW_DIRECTION, dtype=float)
    line /= np.linalg.norm(line)
    side = np.array([line[1], -line[0], 0.0])
    return side + 0.25 * line + np.array([0.0, 0.0, 0.7])


def _translation(point: ArrayLike) -> NDArray[np.float64]:
    transform = np.eye(4)
    transform[:3, 3] = point
    return transform


def _draw_tracker(viewer, position: NDArray[np.float64], look_at: NDArray[np.float64],
                  half_angle: float, markers: NDArray[np.float64], reach: float) -> None:
    """The tracker as a dark box and its view cone out to the farthest marker."""
    import meshcat.geometry as mg

    axis = (look_at - position) / np.linalg.norm(look_at - position)
    length = float(np.max((markers.reshape(-1, 3) - position) @ axis)) * 1.1
    size = 0.04 * reach
    viewer[f"{ROOT}/tracker/body"].set_object(mg.Box([size, size, size]),
                                              mg.MeshLambertMaterial(color=hex_color(TRACKER_RGB)))
    viewer[f"{ROOT}/tracker/body"].set_transform(_translation(position))
    radius = length * math.tan(min(half_angle, math.radians(80.0)))
    viewer[f"{ROOT}/tracker/cone"].set_object(
        mg.Cylinder(length, radiusTop=radius, radiusBottom=0.0),
        mg.MeshLambertMaterial(color=hex_color(CONE_RGB), transparent=True, opacity=0.12))
    viewer[f"{ROOT}/tracker/cone"].set_transform(_look_along(position, axis, length))
