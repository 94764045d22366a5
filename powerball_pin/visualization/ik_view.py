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

import textwrap
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..ik.result import IKResult
from ..ik.topology import TOPOLOGIES, describe
from ..model.kinematics import Kinematics
from ..model.robot_model import DH_FLANGE_FRAME, RobotModel
from ..model.transforms import PoseLike, as_transform
from ..number_format import fixed
from .arm import ArmVisual, hex_color
from .labels import FONT_PIXELS, facing_transform, label_png, png_card
from .screen import REFERENCE_SIZE, ScreenCamera, frame_points
from .stage import floor_grid, set_background, set_camera
from .static_html import RecordingWindow

SOLUTION_COLORS: dict[str, tuple[float, float, float]] = {
    "111": (0.12, 0.47, 0.71),
    "110": (1.00, 0.50, 0.05),
    "011": (0.17, 0.63, 0.17),
    "010": (0.84, 0.15, 0.16),
    "101": (0.58, 0.40, 0.74),
    "100": (0.55, 0.34, 0.29),
    "001": (0.89, 0.47, 0.76),
    "000": (0.09, 0.75, 0.81),
}
"""One colour per topology code (Tableau 10), RGB in [0, 1]."""

NEAREST_RGB = (0.95, 0.72, 0.05)
OUTSIDE_LIMITS_OPACITY = 0.22
ROOT = "ik"
GRID_COLUMNS = 4
TRIAD_COLORS = {"x": 0xE41A1C, "y": 0x2CA02C, "z": 0x1F5FD6}
LABEL_TEXT_PIXELS = 18
"""Font size (pixels) of the smallest label text on the reference screen (its letters are ~12-16 px
tall)."""
SMALL_FONT_PIXELS = int(FONT_PIXELS * 0.7)
VIEW_DIRECTION = (0.0, -1.0, 0.85)
NOTE_WIDTH = 26
"""Characters per line of a label's state note (e.g. the IK's reason), so four cards fit side by
side."""
SCREEN_REGION = (-0.97, 0.97, -0.95, 0.93)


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
        """Its scene path, ``<root>/solution_<code>``."""
        return f"{ROOT}/solution_{self.topology}"


@dataclass
class IKScene:
    """What :func:`draw_ik_solutions` drew: one cell per topology code, the grid spacing (m), the
    camera and the label placements.
    """
    cells: dict[str, SolutionCell] = field(default_factory=dict)
    spacing: tuple[float, float] = (1.0, 1.0)
    camera: ScreenCamera | None = None
    labels: dict[str, tuple[NDArray[np.float64], float, int, int]] = field(default_factory=dict)
    """Code (or ``legend``) -> (centre in the scene, height m, image width px, image height px)."""
    legend_lines: list[str] = field(default_factory=list)
    """The legend's text, first the model and the method that solved it (``result.solver`` has
    the details; it is too long for the card)."""

    @property
    def camera_target(self) -> NDArray[np.float64] | None:
        """The point the camera looks at (3,), m, or None."""
        return None if self.camera is None else self.camera.target

    @property
    def camera_position(self) -> NDArray[np.float64] | None:
        """Where the camera is (3,), m, or None."""
        return None if self.camera is None else self.camera.position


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
    """Target frame: x red, y green, z blue cylinders of ``length`` metres, drawn over everything
    (no depth test), so no wrist housing hides it."""
    import meshcat.geometry as mg

    radius = 0.05 * length
    turn = {  # meshcat cylinders lie along their local y axis
        "x": np.array([[0, 1, 0, 0], [-1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]]),
        "y": np.eye(4),
        "z": np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1.0]]),
    }
    for axis, index in (("x", 0), ("y", 1), ("z", 2)):
        offset = np.eye(4)
        offset[:3, 3] = 0.5 * length * np.eye(3)[index]
        node[axis].set_object(
            mg.Cylinder(length, radius),
            mg.MeshBasicMaterial(color=TRIAD_COLORS[axis], opacity=0.99, depthTest=False),
        )
        node[axis].set_transform(offset @ turn[axis])
    node["origin"].set_object(
        mg.Sphere(1.8 * radius), mg.MeshBasicMaterial(color=0x202020, opacity=0.99, depthTest=False)
    )
    node.set_transform(transform)


def _label_lines(
    code: str, note: str, q: NDArray[np.float64] | None, table_words: bool = True
) -> list[str]:
    """Code, its Table 4.3 words (two lines, Powerball kernel only), the state (wrapped at
    :data:`NOTE_WIDTH` characters) and the joint angles (rad, two lines)."""
    lines = [code]
    if table_words:
        words = describe(code).split(", ")
        lines += [f"{words[0]}, {words[1]},", words[2]]
    lines += textwrap.wrap(note, NOTE_WIDTH)
    if q is not None:
        lines += [
            "q1-3 " + " ".join(fixed(v, 2, sign=True) for v in q[:3]),
            "q4-6 " + " ".join(fixed(v, 2, sign=True) for v in q[3:]) + " rad",
        ]
    return lines


def _spread(xs: list[float], width: float, gap: float = 0.02, edge: float = 0.985) -> list[float]:
    """NDC x of a row of cards ``width`` wide: their own x, spread about the row's centre when
    closer than ``width + gap``, then shifted (or, when wider than the screen, squeezed) to stay
    within +-``edge``."""
    out = np.asarray(xs, dtype=float)
    step = width + gap
    if out.size > 1 and np.diff(out).min() < step:
        centre = 0.5 * (out[0] + out[-1])
        out = centre + step / np.diff(out).min() * (out - centre)
    low, high = -edge + 0.5 * width, edge - 0.5 * width
    if out[-1] - out[0] > high - low:
        out = low + (out - out[0]) * (high - low) / (out[-1] - out[0])
    out = out + max(0.0, low - out[0]) - max(0.0, out[-1] - high)
    return [float(x) for x in out]


def _point_at(
    camera: ScreenCamera, ndc: tuple[float, float], reference: NDArray[np.float64]
) -> NDArray[np.float64]:
    """The point seen at ``ndc`` at the depth of ``reference``."""
    back, right, up = camera.axes
    depth = camera.distance - (reference - camera.target) @ back
    return camera.position + depth * (
        -back + camera.tan_half * (ndc[0] * camera.aspect * right + ndc[1] * up)
    )


def _metres_per_pixel(
    camera: ScreenCamera, point: NDArray[np.float64], size: tuple[int, int]
) -> float:
    """Size of one screen pixel (m) at the depth of ``point`` on a ``size`` window."""
    back, _, _ = camera.axes
    depth = camera.distance - (point - camera.target) @ back
    return float(2 * depth * camera.tan_half / size[1])


def draw_ik_solutions(viewer, model: RobotModel, result, transform_target_to_world: PoseLike,
                      spacing: tuple[float, float] | None = None,
                      screen_size: tuple[int, int] = REFERENCE_SIZE) -> IKScene:
    """Draw an :class:`~powerball_pin.ik.IKResult` of the pose ``transform_target_to_world``.

    The camera frames all cells and labels on a ``screen_size`` window, and each label is sized
    for its depth so its smallest text is :data:`LABEL_TEXT_PIXELS` tall there.

    Args:
        viewer: the ``meshcat.Visualizer``.
        model: the robot.
        result: the IK result (every branch, with its state).
        transform_target_to_world: the target pose, m (any pose of
            :func:`~powerball_pin.model.transforms.as_transform`).
        spacing: (columns, rows) distance between grid cells, m (default: the arms' own extent
            plus a margin).
        screen_size: (width, height) of the window the layout is made for, pixels.

    Returns:
        The layout (cells, camera, label placements) that was drawn.
    """
    target = np.array(as_transform(transform_target_to_world, "target pose"), dtype=float)
    kinematics = Kinematics(model)
    by_code = {s.topology: s for s in result.all_solutions}
    usable = {s.topology for s in result.solutions}
    nearest = result.nearest
    scale = max(0.3, float(np.sum(np.abs(model.dh_table()[:, 1:3]))))

    origins = [target[:3, 3], model.transform_base_to_world[:3, 3]]
    for solution in by_code.values():
        origins.extend(_link_origins(kinematics, solution.q))
    points = np.asarray(origins)
    low, high = points.min(axis=0), points.max(axis=0)
    if spacing is None:
        margin = 0.3 * scale
        spacing = (max(float(high[0] - low[0]) + margin, 1.0 * scale),
                   max(float(high[1] - low[1]) + margin + 0.9 * scale, 1.6 * scale))
    codes_drawn = _codes_to_draw(result)
    table_words = (
        "Powerball kernel" in result.solver
    )  # Table 4.3's words describe the Powerball's branches
    columns = max(GRID_COLUMNS, int(np.ceil(len(codes_drawn) / 2)))
    rows = int(np.ceil(len(codes_drawn) / columns))
    scene = IKScene(spacing=spacing)
    width = (columns - 1) * spacing[0]
    depth = (rows - 1) * spacing[1]
    set_background(viewer)
    triad_length = 0.22 * scale

    content: list[NDArray[np.float64]] = []
    cards: dict[str, tuple[list[str], NDArray[np.float64], tuple[float, float, float]]] = {}
    for k, code in enumerate(codes_drawn):
        column, row = k % columns, k // columns
        placement = _translation(column * spacing[0], (rows - 1 - row) * spacing[1])
        color = _solution_color(code, k, len(codes_drawn))
        solution = by_code.get(code)
        state, q, note = _cell_state(model, result, code, solution, usable, nearest)
        cell = SolutionCell(code, placement, state, q, note, color)
        scene.cells[code] = cell
        node = viewer[cell.path]

        if q is not None:
            opacity = OUTSIDE_LIMITS_OPACITY if state == "outside_limits" else 1.0
            arm = ArmVisual(viewer, kinematics, f"{cell.path}/arm", (*color, opacity), placement)
            arm.display(q)
            content.append(_link_origins(kinematics, q) + placement[:3, 3])
        triad = placement @ target
        _triad(node["target"], triad, triad_length)
        content.append(triad[:3, 3] + triad_length * np.vstack([np.zeros(3), triad[:3, :3].T]))
        if state == "nearest":
            _nearest_plate(node["nearest_plate"], placement, 0.5 * (low + high), spacing)
        base = placement[:3, 3] + model.transform_base_to_world[:3, 3] * np.array([1.0, 1.0, 0.0])
        text_rgb = (
            (0.1, 0.1, 0.12) if state not in ("outside_limits", "missing") else (0.38, 0.38, 0.42)
        )
        anchor = np.array([base[0], placement[1, 3] + low[1] - 0.25 * scale, 0.0])
        cards[code] = (_label_lines(code, note, q, table_words), anchor, text_rgb)

    legend = _legend_lines(model, result, codes_drawn, table_words, nearest)
    scene.legend_lines = legend
    pngs = _card_images(scene, cards, legend)
    camera = _place_labels(viewer, scene, cards, pngs, content, codes_drawn, columns, rows,
                           screen_size)
    cell_low = low - 0.5 * np.array([spacing[0], spacing[1], 0.0])
    floor_grid(
        viewer[f"{ROOT}/floor"],
        cell_low,
        cell_low + np.array([width + spacing[0], depth + spacing[1], 0.0]),
    )
    set_camera(viewer, camera.target, camera.position)
    return scene


def _nearest_plate(node, placement: NDArray[np.float64], centre: NDArray[np.float64],
                   spacing: tuple[float, float]) -> None:
    """The gold plate under the cell of the solution nearest to the previous configuration."""
    import meshcat.geometry as mg

    x, y, _ = placement[:3, 3] + centre
    node.set_object(mg.Box([0.92 * spacing[0], 0.92 * spacing[1], 0.006]),
                    mg.MeshLambertMaterial(color=hex_color(NEAREST_RGB), opacity=0.55))
    node.set_transform(_translation(x, y, -0.004))


def _card_images(scene: IKScene, cards: dict, legend: list[str]) -> dict:
    """The label cards as PNGs (each cell's, bordered in its colour or gold, and the legend)."""
    pngs = {
        code: label_png(
            lines,
            text_rgb=rgb,
            background_rgb=(1.0, 1.0, 1.0),
            background_alpha=1.0,
            border_rgb=NEAREST_RGB
            if scene.cells[code].state == "nearest"
            else scene.cells[code].color,
        )
        for code, (lines, _, rgb) in cards.items()
    }
    pngs["legend"] = label_png(legend, background_alpha=1.0, border_rgb=(0.3, 0.3, 0.35))
    return pngs


def _cell_state(model: RobotModel, result, code: str, solution, usable: set, nearest,
                ) -> tuple[str, NDArray[np.float64] | None, str]:
    """(state, q rad or None, note) of one branch's cell: missing, outside the limits (naming
    the joints), nearest to the previous configuration or within the limits; singular noted."""
    if solution is None:
        state, q = "missing", None
        note = result.dropped.get(code, "no solution")
    elif not solution.within_limits:
        state, q = "outside_limits", np.asarray(solution.q, dtype=float)
        joints = _violations(model, q)
        note = (
            "outside limits: joint " + ", ".join(str(j) for j in joints)
            if joints
            else "outside limits"
        )
    else:
        q = np.asarray(solution.q, dtype=float)
        state = (
            "nearest" if nearest is not None and nearest.topology == code else "within_limits"
        )
        note = (
            "nearest to previous"
            if state == "nearest"
            else ("within limits" if code in usable else result.dropped.get(code, ""))
        )
    if solution is not None and solution.singular:
        note += (
            f" (singular: {solution.singularity})" if solution.singularity else " (singular)"
        )
    return state, q, note


def _legend_lines(model: RobotModel, result, codes_drawn: Sequence[str], table_words: bool,
                  nearest) -> list[str]:
    """The legend: the model and the method, what the codes mean, how to read the cells."""
    heading = (
        "IK solutions: Table 4.3 codes (wrist, elbow, shoulder); q in rad"
        if table_words
        else f"IK solutions: {len(codes_drawn)} branches ({result.geometry_class} class); q in rad"
    )
    legend = [
        f"model {model.name}, solved by {method_title(result.method)}",
        heading,
        f"target ({result.frame}): triad x/y/z = red/green/blue; "
        + (
            "gold plate: nearest to previous; "
            if nearest is not None
            else "no previous configuration; "
        )
        + "translucent: outside joint limits",
    ]
    return legend


def _place_labels(viewer, scene: IKScene, cards: dict, pngs: dict,
                  content: list[NDArray[np.float64]], codes_drawn: Sequence[str], columns: int,
                  rows: int, screen_size: tuple[int, int]):
    """Frame the arms between the label bands and draw every card facing the camera.

    Back-row labels go in a band at the top, front-row labels and the legend in bands at the
    bottom, each card sized for its depth so its text is :data:`LABEL_TEXT_PIXELS` on screen.
    Returns the camera.
    """
    pixel_height = {
        name: LABEL_TEXT_PIXELS / SMALL_FONT_PIXELS * png[2] for name, png in pngs.items()
    }
    to_ndc = 2.0 / screen_size[1]
    card_band = max(pixel_height[code] for code in cards) * to_ndc
    legend_band = pixel_height["legend"] * to_ndc
    gap = 0.03
    x0, x1, y0, y1 = SCREEN_REGION
    region = (
        x0 + 0.05,
        x1 - 0.05,
        y0 + legend_band + card_band + 3 * gap,
        y1 - card_band - 2 * gap,
    )
    camera = frame_points(
        np.vstack(content), VIEW_DIRECTION, region, screen_size[0] / screen_size[1]
    )
    scene.camera = camera
    placements = {}
    card_width = (
        max(pixel_height[code] * pngs[code][1] / pngs[code][2] for code in cards)
        * 2.0
        / screen_size[0]
    )
    for row in range(rows):
        codes = codes_drawn[row * columns:(row + 1) * columns]
        xs = _spread([float(camera.ndc(cards[code][1])[0, 0]) for code in codes], card_width)
        y_ndc = y1 - 0.5 * card_band if row == 0 else y0 + legend_band + gap + 0.5 * card_band
        for code, x_ndc in zip(codes, xs, strict=True):
            placements[code] = (x_ndc, y_ndc, cards[code][1])
    placements["legend"] = (0.0, y0 + 0.5 * legend_band, np.array([*camera.target[:2], 0.0]))
    for name, (x_ndc, y_ndc, anchor) in placements.items():
        png, width_px, height_px = pngs[name]
        centre_point = _point_at(camera, (x_ndc, y_ndc), anchor)
        height = pixel_height[name] * _metres_per_pixel(camera, centre_point, screen_size)
        path = f"{ROOT}/legend" if name == "legend" else f"{scene.cells[name].path}/label"
        viewer[path].set_object(png_card(png, width_px, height_px, height, depth_test=False))
        viewer[path].set_transform(
            facing_transform(centre_point, centre_point + camera.position - camera.target)
        )
        scene.labels[name] = (centre_point, height, width_px, height_px)
    return camera


METHOD_TITLES = {
    "analytic": "closed form",
    "refined": "refinement (closed-form seeds + damped Newton)",
    "search": "general 6R search",
}


def method_title(method: str) -> str:
    """How an IK result was solved, in words: ``closed form``, ``refinement (closed-form seeds +
    damped Newton)``, ``general 6R search`` (an unknown method as it is).

    Args:
        method: ``IKResult.method``.

    Returns:
        The words for the view's legend.
    """
    return METHOD_TITLES.get(method, method)


def _codes_to_draw(result: IKResult) -> tuple[str, ...]:
    """Every branch of a closed-form class (Table 4.3's eight); for a general 6R arm, the solutions
    found."""
    if tuple(result.topologies) == TOPOLOGIES:
        return TOPOLOGIES
    found = {s.topology for s in result.all_solutions}
    return tuple(code for code in result.topologies if code in found) or tuple(
        result.topologies[:1]
    )


def _solution_color(code: str, index: int, count: int) -> tuple[float, float, float]:
    """Table 4.3 codes keep their colours; other branch codes get evenly spaced hues."""
    if code in SOLUTION_COLORS:
        return SOLUTION_COLORS[code]
    import colorsys

    return colorsys.hsv_to_rgb(index / max(count, 1), 0.75, 0.85)


def ik_view(
    model: RobotModel,
    transform_target_to_world: PoseLike,
    previous: ArrayLike | None = None,
    frame: str = DH_FLANGE_FRAME,
    viewer=None,
    respect_limits: bool = True,
):
    """Solve the IK of the pose and draw it.

    Args:
        model: the robot.
        transform_target_to_world: the target pose of ``frame``, m: a 4x4 array, ``pin.SE3``,
            scipy ``RigidTransform`` or :class:`~powerball_pin.model.transforms.Pose`.
        previous: (dof,) configuration the solutions are sorted by, rad, or None.
        frame: the frame that reaches the target.
        viewer: a ``meshcat.Visualizer``, or None for a new :class:`RecordingWindow`'s (for
            ``RecordingWindow.write_html``; ``viewer.window`` is the recording).
        respect_limits: mark branches outside the joint limits as unusable.

    Returns:
        ``(viewer, IKResult, IKScene)``.
    """
    from ..ik import solve_ik

    target = as_transform(transform_target_to_world, "target pose")
    result = solve_ik(model, target, frame=frame, previous=previous,
                      respect_limits=respect_limits)
    if viewer is None:
        viewer = RecordingWindow().visualizer()
    scene = draw_ik_solutions(viewer, model, result, target)
    return viewer, result, scene
