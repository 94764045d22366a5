"""The browser page of ``powerball serve`` (``GET /``), the interactive ``powerball view ik``.

The page is built once per model snapshot, on the worker thread: a Meshcat scene recorded by
:class:`~powerball_pin.visualization.static_html.RecordingWindow` (the same arm geometry as the
views: :class:`~powerball_pin.visualization.arm.ArmVisual`), with one arm per IK branch code
under ``/meshcat/service/solution_<code>`` (hidden until a solution of that code is drawn, in the
code's colour of :data:`~powerball_pin.visualization.ik_view.SOLUTION_COLORS`) and the target
frame under ``/meshcat/service/target`` (x / y / z = red / green / blue). The page script
(``page.html`` beside this module) replays the scene into Meshcat's viewer and then, whenever the
target moves (its numeric fields, or a Shift + drag in the scene), asks the service:
``POST /v1/ik`` for the solutions and ``POST /v1/view/arm_poses`` for the pose of every link of
each, and redraws. Nothing is solved in the browser.
"""

from __future__ import annotations

import base64
import json
from importlib import resources
from typing import Any

import numpy as np

from ..model.robot_model import DH_FLANGE_FRAME
from .operations import Limits
from .requests import number_array, parse_body
from .state import ModelSnapshot

ROOT = "service"
HOME_SAMPLES = 256
"""The first target is the flange pose of one of this many configurations (a fixed random draw
inside the joint limits): the one whose flange is farthest from the base axis at a height between
0.25 and 0.75 of the arm's reach, so the solutions spread out; reachable by construction."""
MAX_ARMS = 16


def home_configuration(snapshot: ModelSnapshot) -> np.ndarray:
    """The joint angles whose flange pose is the page's first target.

    Args:
        snapshot: the model.

    Returns:
        (dof,) joint angles, rad.
    """
    candidates = snapshot.model.random_configurations(HOME_SAMPLES, np.random.default_rng(0))
    positions = snapshot.kinematics.transforms_frame_to_world(candidates)[:, :3, 3]
    height = positions[:, 2] / _reach(snapshot)
    score = np.hypot(positions[:, 0], positions[:, 1]) - 10.0 * ((height < 0.25) | (height > 0.75))
    return candidates[int(np.argmax(score))]


def _reach(snapshot: ModelSnapshot) -> float:
    return float(np.sum(np.abs(snapshot.model.dh_table()[:, 1:3]))) or 1.0


def _colors(codes: tuple[str, ...]) -> list[tuple[float, float, float]]:
    import colorsys

    from ..visualization.ik_view import SOLUTION_COLORS

    return [SOLUTION_COLORS.get(code, colorsys.hsv_to_rgb(k / len(codes), 0.75, 0.85))
            for k, code in enumerate(codes)]


def _scene(snapshot: ModelSnapshot) -> dict[str, Any]:
    import meshcat.geometry as mg

    from ..visualization.arm import ArmVisual, hex_color
    from ..visualization.stage import floor_grid, set_background, set_camera
    from ..visualization.static_html import RecordingWindow

    window = RecordingWindow()
    viewer = window.visualizer()
    codes = tuple(snapshot.solver.topologies)[:MAX_ARMS]
    kinematics = snapshot.kinematics
    home = home_configuration(snapshot)
    target = kinematics.transform_frame_to_world(home, DH_FLANGE_FRAME)
    reach = _reach(snapshot)
    set_background(viewer)
    floor_grid(viewer, (-0.8 * reach, -0.8 * reach), (0.8 * reach, 0.8 * reach),
               spacing=round(max(reach / 10, 0.05), 2))
    out = target[:2, 3] / max(float(np.hypot(*target[:2, 3])), 1e-9)  # the arm reaches this way
    side = np.array([out[1], -out[0]])  # the camera looks at it from the side
    look = np.array([*(0.4 * target[:2, 3]), 0.35 * reach])
    set_camera(viewer, look, look + np.array([*(reach * (1.4 * side + 0.3 * out)), 0.6 * reach]))
    arms = []
    for code, color in zip(codes, _colors(codes), strict=True):
        arm = ArmVisual(viewer, kinematics, f"{ROOT}/solution_{code}", (*color, 0.85))
        arm.display(home)
        viewer[arm.root].set_property("visible", False)
        arms.append(arm)
    length = 0.2 * reach
    viewer[f"{ROOT}/target/axes"].set_object(mg.triad(length))
    viewer[f"{ROOT}/target/origin"].set_object(
        mg.Sphere(0.06 * length), mg.MeshBasicMaterial(color=hex_color((0.1, 0.1, 0.1))))
    viewer[f"{ROOT}/target"].set_transform(target)
    config = {
        "root": f"/meshcat/{ROOT}", "topologies": list(codes),
        "colors": [f"#{hex_color(c):06x}" for c in _colors(codes)],
        "nodes": list(arms[0].link_transforms(home)) if arms else [],
        "position_m": target[:3, 3].tolist(),
        "quaternion_wxyz": _quaternion(target), "frame": DH_FLANGE_FRAME,
        "previous_q_rad": home.tolist(), "joint_names": snapshot.model.joint_names,
        "model_source": snapshot.source, "model_revision": snapshot.revision,
    }
    return {"commands": [base64.b64encode(c.packed).decode("ascii") for c in window.commands],
            "config": config, "arm": arms[0] if arms else None}


def _quaternion(transform: np.ndarray) -> list[float]:
    from ..model.transforms import quaternion_from_rotation

    return quaternion_from_rotation(transform[:3, :3]).tolist()


def _view(snapshot: ModelSnapshot) -> dict[str, Any]:
    view = snapshot.views.get("page")
    if view is None:
        view = snapshot.views["page"] = _scene(snapshot)
    return view


def page_html(snapshot: ModelSnapshot) -> str:
    """The page: Meshcat's viewer script, the recorded scene and the page script.

    Args:
        snapshot: the model.

    Returns:
        The HTML text (about 1 MB, most of it Meshcat's viewer).

    Raises:
        OSError: Meshcat's viewer script or the page template cannot be read.
    """
    from html import escape

    from ..visualization.static_html import viewer_script

    view = _view(snapshot)
    template = resources.files("powerball_pin.service").joinpath("page.html").read_text("utf-8")
    script = viewer_script().replace("</script", "<\\/script")
    title = f"powerball serve: {snapshot.source}"

    def safe(value: Any) -> str:
        return json.dumps(value).replace("</", "<\\/")

    return (template.replace("{{title}}", escape(title))
            .replace("{{viewer_script}}", script)
            .replace("{{commands}}", safe(view["commands"]))
            .replace("{{config}}", safe(view["config"])))


def arm_poses(snapshot: ModelSnapshot, data: bytes, limits: Limits) -> dict[str, Any]:
    """``POST /v1/view/arm_poses``: where the page draws each link of an arm at each configuration.

    Args:
        snapshot: the model.
        data: body ``{"q_rad": K x dof}`` (K at most 16, the most IK solutions of one pose).
        limits: the service limits.

    Returns:
        ``nodes`` (scene-node names below an arm's root) and ``matrices_column_major_m``
        (K x nodes x 16: each node's 4x4 pose in the arm's frame, column by column as Meshcat
        reads it, translation in metres).

    Raises:
        RequestError: 400 malformed, 413 more than 16 configurations.
    """
    body = parse_body(data, ("q_rad",), ("q_rad",))
    q = number_array(body["q_rad"], "q_rad", (None, snapshot.model.dof), "rad", MAX_ARMS)
    arm = _view(snapshot)["arm"]
    names: list[str] = []
    matrices = []
    for qk in q:
        transforms = arm.link_transforms(qk)
        names = list(transforms)
        matrices.append([np.asarray(t).T.reshape(-1).tolist() for t in transforms.values()])
    return {"model_revision": snapshot.revision, "nodes": names,
            "matrices_column_major_m": matrices}


VIEW_OPERATIONS = {"/v1/view/arm_poses": arm_poses}
"""Path -> computation of the page's POST endpoints."""
