"""Every inverse-kinematics solution of one pose at once (thesis Table 4.3).

The eight topology codes are laid out side by side in a 4 x 2 grid in Table
4.3 order (elbow-up codes in the back row), one arm per cell in its own colour,
each under its own Meshcat tree node ``ik/solution_<code>`` (a toggle per
solution), with a label card giving the code, its words and its state. The
target pose is drawn as an x/y/z (red/green/blue) triad in every cell, so the
flange of every correct solution sits on its triad. The solution nearest the
previous configuration has a gold floor plate and a gold label border;
solutions outside the joint limits are drawn translucent with the violated
joints named; codes without a solution get an empty cell with the reason.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..ik.topology import TOPOLOGIES, describe
from ..model.kinematics import Kinematics
from ..model.robot_model import RobotModel
from .arm import ArmVisual, hex_color
from .labels import add_label
from .stage import floor_grid, set_background, set_camera
from .static_html import RecordingWindow

SOLUTION_COLORS: dict[str, tuple[float, float, float]] = {
    "111": (0.12, 0.47, 0.71), "110": (1.00, 0.50, 0.05), "011": (0.17, 0.63, 0.17), "010": (0.84, 0.15, 0.16),
    "101": (0.58, 0.40, 0.74), "100": (0.55, 0.34, 0.29), "001": (0.89, 0.47, 0.76), "000": (0.09, 0.75, 0.81),
}
"""One colour per topology code (Tableau 10), RGB in [0, 1]."""

NEAREST_RGB = (0.95, 0.72, 0.05)
OUTSIDE_LIMITS_OPACITY = 0.22
ROOT = "ik"
GRID_COLUMNS = 4


@dataclass(frozen=True)
class SolutionCell:
    """What is drawn for one topology code."""

    topology: str
    transform_world_to_scene: NDArray[np.float64]  # pose of this cell's copy of the world
    state: str  # "nearest", "within_limits", "outside_limits" or "missing"
    q: NDArray[np.float64] | None
    note: str
    color: tuple[float, float, float]

    @property
    def path(self) -> str:
        return f"{ROOT}/solution_{self.topology}"


@dataclass
class IKScene:
    cells: dict[str, SolutionCell] = field(default_factory=dict)
    spacing: tuple[float, float] = (1.0, 1.0)
    camera_target: NDArray[np.float64] | None = None
    camera_position: NDArray[np.float64] | None = None


def _translation(x: float, y: float, z: float = 0.0) -> NDArray[np.float64]:
    pose = np.eye(4)
    pose[:3, 3] = (x, y, z)
    return pose


def _link_origins(kinematics: Kinematics, q: ArrayLike) -> NDArray[np.float64]:
    return np.vstack([kinematics.joint_placements(q)[:, :3, 3],
                      kinematics.transform_frame_to_world(q)[:3, 3],
                      kinematics.robot_model.transform_base_to_world[:3, 3]])


def _violations(model: RobotModel, q: NDArray[np.float64]) -> list[int]:
    lower, upper = model.joint_limits()
    return [i + 1 for i in range(model.dof) if q[i] < lower[i] - 1e-10 or q[i] > upper[i] + 1e-10]


def _triad(node, transform: NDArray[np.float64], length: float) -> None:
    """Target frame: x red, y green, z blue cylinders of ``length`` metres."""
    import meshcat.geometry as mg

    radius = 0.045 * length
    turn = {  # meshcat cylinders lie along their local y axis
        "x": np.array([[0, 1, 0, 0], [-1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]]),
        "y": np.eye(4),
        "z": np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1.0]]),
    }
    colors = {"x": 0xE41A1C, "y": 0x2CA02C, "z": 0x1F5FD6}
    for axis, index in (("x", 0), ("y", 1), ("z", 2)):
        offset = np.eye(4)
        offset[:3, 3] = 0.5 * length * np.eye(3)[index]
        node[axis].set_object(mg.Cylinder(length, radius), mg.MeshLambertMaterial(color=colors[axis]))
        node[axis].set_transform(offset @ turn[axis])
    node["origin"].set_object(mg.Sphere(1.6 * radius), mg.MeshLambertMaterial(color=0x202020))
    node.set_transform(transform)


def draw_ik_solutions(viewer, model: RobotModel, result, transform_target_to_world: ArrayLike,
                      spacing: tuple[float, float] | None = None) -> IKScene:
    """Draw an :class:`~powerball_pin.ik.IKResult` of the pose ``transform_target_to_world``.

    ``spacing`` (m) between grid columns and rows defaults to the arms' own
    extent plus a margin. Returns the layout (cells, camera) that was drawn.
    """
    import meshcat.geometry as mg

    target = np.asarray(transform_target_to_world, dtype=float)
    kinematics = Kinematics(model)
    by_code = {s.topology: s for s in result.all_solutions}
    usable = {s.topology for s in result.solutions}
    nearest = result.nearest
    scale = max(0.3, float(np.sum(np.abs(model.dh_table()[:, 1:3]))))

    points = [target[:3, 3], model.transform_base_to_world[:3, 3]]
    for solution in by_code.values():
        points.extend(_link_origins(kinematics, solution.q))
    points = np.asarray(points)
    low, high = points.min(axis=0), points.max(axis=0)
    if spacing is None:
        margin = 0.3 * scale
        spacing = (max(float(high[0] - low[0]) + margin, 0.95 * scale),
                   max(float(high[1] - low[1]) + margin + 0.6 * scale, 1.3 * scale))
    rows = int(np.ceil(len(TOPOLOGIES) / GRID_COLUMNS))
    scene = IKScene(spacing=spacing)

    width = (GRID_COLUMNS - 1) * spacing[0]
    depth = (rows - 1) * spacing[1]
    centre = np.array([0.5 * width, 0.5 * depth, 0.0]) + 0.5 * (low + high) * np.array([1.0, 1.0, 0.0])
    scene.camera_target = centre + np.array([0.0, -0.12 * depth, 0.2 * float(high[2])])
    scene.camera_position = scene.camera_target + np.array([0.0, -0.36 * width - 0.75 * depth,
                                                            0.3 * width + 1.1 * depth])
    view = scene.camera_position - scene.camera_target  # labels face the view direction, all alike
    set_background(viewer)

    for k, code in enumerate(TOPOLOGIES):
        column, row = k % GRID_COLUMNS, k // GRID_COLUMNS
        placement = _translation(column * spacing[0], (rows - 1 - row) * spacing[1])
        color = SOLUTION_COLORS[code]
        solution = by_code.get(code)
        if solution is None:
            state, q = "missing", None
            note = result.dropped.get(code, "no solution")
        elif not solution.within_limits:
            state, q = "outside_limits", np.asarray(solution.q, dtype=float)
            joints = _violations(model, q)
            note = "outside limits: joint " + ", ".join(str(j) for j in joints) if joints else "outside limits"
        else:
            q = np.asarray(solution.q, dtype=float)
            state = "nearest" if nearest is not None and nearest.topology == code else "within_limits"
            note = "nearest to previous" if state == "nearest" else ("within limits" if code in usable else
                                                                         result.dropped.get(code, ""))
        if solution is not None and solution.singular:
            note += f" (singular: {solution.singularity})" if solution.singularity else " (singular)"
        cell = SolutionCell(code, placement, state, q, note, color)
        scene.cells[code] = cell
        node = viewer[cell.path]

        if q is not None:
            opacity = OUTSIDE_LIMITS_OPACITY if state == "outside_limits" else 1.0
            arm = ArmVisual(viewer, kinematics, f"{cell.path}/arm", (*color, opacity), placement)
            arm.display(q)
        _triad(node["target"], placement @ target, 0.16 * scale)
        if state == "nearest":
            x, y, _ = placement[:3, 3] + 0.5 * (low + high)
            plate = _translation(x, y, -0.004)
            node["nearest_plate"].set_object(
                mg.Box([0.92 * spacing[0], 0.92 * spacing[1], 0.006]),
                mg.MeshLambertMaterial(color=hex_color(NEAREST_RGB), opacity=0.55))
            node["nearest_plate"].set_transform(plate)
        base = placement[:3, 3] + model.transform_base_to_world[:3, 3] * np.array([1.0, 1.0, 0.0])
        text_rgb = (0.1, 0.1, 0.12) if state != "outside_limits" and state != "missing" else (0.45, 0.45, 0.48)
        front = np.array([base[0], placement[1, 3] + low[1] - 0.12 * scale, 0.1 * scale])
        add_label(node["label"], [code, describe(code), note], front, front + view, height=0.24 * scale, text_rgb=text_rgb,
                  background_rgb=(1.0, 1.0, 1.0), background_alpha=1.0,
                  border_rgb=NEAREST_RGB if state == "nearest" else color)

    legend = ["IK solutions, Table 4.3 codes (wrist, elbow, shoulder)",
              f"target: {result.frame}, triad x/y/z = red/green/blue",
              "gold plate: nearest to previous" if nearest is not None else "no previous configuration given",
              "translucent: outside joint limits"]
    legend_position = centre + np.array([0.0, -0.5 * depth - 0.75 * spacing[1], 0.0])
    add_label(viewer[f"{ROOT}/legend"], legend, legend_position, legend_position + view, height=0.3 * scale, background_alpha=1.0, border_rgb=(0.3, 0.3, 0.35))
    cell_low = low - 0.5 * np.array([spacing[0], spacing[1], 0.0])
    floor_grid(viewer[f"{ROOT}/floor"], cell_low, cell_low + np.array([width + spacing[0], depth + spacing[1], 0.0]))
    set_camera(viewer, scene.camera_target, scene.camera_position)
    return scene


def ik_view(model: RobotModel, transform_target_to_world: ArrayLike, previous: ArrayLike | None = None,
            frame: str = "flange", viewer=None, respect_limits: bool = True):
    """Solve the IK of the pose and draw it; returns ``(viewer, IKResult, IKScene)``.

    ``viewer`` defaults to a new :class:`RecordingWindow`'s visualizer (for
    ``RecordingWindow.write_html``; ``viewer.window`` is the recording).
    """
    from ..ik import solve_ik

    result = solve_ik(model, transform_target_to_world, frame=frame, previous=previous,
                      respect_limits=respect_limits)
    if viewer is None:
        viewer = RecordingWindow().visualizer()
    scene = draw_ik_solutions(viewer, model, result, transform_target_to_world)
    return viewer, result, scene
