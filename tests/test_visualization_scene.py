"""Scene content of the Meshcat views, without a browser: the recorded command tree against FK and
IK truth."""

from __future__ import annotations

import base64
import json
import re

import numpy as np
import pytest
import umsgpack

from powerball_pin.ik import TOPOLOGIES, solve_ik
from powerball_pin.model.dh_kinematics import forward_kinematics_dh, joint_frame_transforms
from powerball_pin.model.model_file import default_model
from powerball_pin.model.transforms import transform_from_xyz_rpy
from powerball_pin.model.urdf import visual_scale
from powerball_pin.visualization.arm import ArmVisual
from powerball_pin.visualization.ik_view import (
    OUTSIDE_LIMITS_OPACITY,
    SOLUTION_COLORS,
    draw_ik_solutions,
)
from powerball_pin.visualization.static_html import RecordingWindow

MODEL = default_model()
Q = np.array([0.4, -0.6, 1.1, 0.3, -0.8, 0.5])


def _object_data(window: RecordingWindow, path: str) -> dict:
    commands = [c for c in window.commands if c.type == "set_object" and c.path == path]
    assert commands, f"no object at {path}"
    return commands[-1].data["object"]


def _tz(dz: float) -> np.ndarray:
    pose = np.eye(4)
    pose[2, 3] = dz
    return pose


def test_recording_window_keeps_commands_in_order_and_the_page_replays_them_all():
    window = RecordingWindow()
    viewer = window.visualizer()
    import meshcat.geometry as mg

    viewer["a/box"].set_object(mg.Box([0.1, 0.2, 0.3]))
    viewer["a/box"].set_transform(transform_from_xyz_rpy([1, 2, 3], [0.1, 0.2, 0.3]))
    viewer["b"].set_object(mg.Sphere(0.1))
    viewer["a"].delete()
    assert [c.type for c in window.commands] == [
        "set_object",
        "set_transform",
        "set_object",
        "delete",
    ]
    assert window.object_paths() == ["/meshcat/b"]
    np.testing.assert_allclose(window.last_transform("/meshcat/a/box"),
                               transform_from_xyz_rpy([1, 2, 3], [0.1, 0.2, 0.3]), atol=1e-12)

    page = window.html("test <page>")
    assert "<title>test &lt;page&gt;</title>" in page
    assert "MeshCat.Viewer" in page and "handle_command_bytearray" in page
    assert not re.search(r"<script[^>]+src=|<link[^>]+href=|fetch\(", page.split("var commands")[1])
    encoded = json.loads(re.search(r"var commands = (\[.*?\]);", page, re.S).group(1))
    assert [umsgpack.unpackb(base64.b64decode(e)) for e in encoded] == [
        c.data for c in window.commands
    ]


def test_arm_links_sit_on_the_dh_frames():
    window = RecordingWindow()
    arm = ArmVisual(window.visualizer(), MODEL, "arm")
    arm.display(Q)
    frames = joint_frame_transforms(MODEL, Q[None])[0]
    for i in range(1, 7):
        pose = window.scene_transform(
            f"/meshcat/arm/visuals/link_{i}_0"
        )  # joint housing at joint i
        np.testing.assert_allclose(pose[:3, 3], frames[i - 1, :3, 3], atol=1e-12)
        np.testing.assert_allclose(pose[:3, 2], frames[i - 1, :3, 2], atol=1e-12)
    flange_disc = window.scene_transform("/meshcat/arm/visuals/dh_flange_0")
    offset = -0.1 * 0.045 * visual_scale(MODEL)  # the URDF's flange disc below the flange frame
    np.testing.assert_allclose(
        flange_disc, forward_kinematics_dh(MODEL, Q) @ _tz(offset), atol=1e-12
    )
    assert len(arm.geometry_names) == len(
        [p for p in window.object_paths() if p.startswith("/meshcat/arm/")]
    )


def test_ik_view_draws_eight_labelled_arms_whose_flanges_sit_on_the_target_triads():
    target = forward_kinematics_dh(MODEL, Q)
    previous = Q + 0.03
    result = solve_ik(MODEL, target, previous=previous)
    window = RecordingWindow()
    scene = draw_ik_solutions(window.visualizer(), MODEL, result, target)
    assert list(scene.cells) == list(TOPOLOGIES)
    origins = np.array([c.transform_world_to_scene[:3, 3] for c in scene.cells.values()])
    gaps = np.linalg.norm(origins[:, None] - origins[None], axis=2) + np.eye(8) * 1e9
    assert gaps.min() >= min(scene.spacing) - 1e-12  # one cell per solution, side by side

    paths = window.object_paths()
    lower, upper = MODEL.joint_limits()
    within = {}
    for code, cell in scene.cells.items():
        root = f"/meshcat/ik/solution_{code}"
        assert f"{root}/label" in paths and f"{root}/target/x" in paths
        assert cell.q is not None, f"{code}: the nominal arm has eight solutions for this pose"
        triad = window.scene_transform(f"{root}/target")
        np.testing.assert_allclose(triad, cell.transform_world_to_scene @ target, atol=1e-12)
        disc = window.scene_transform(f"{root}/arm/visuals/dh_flange_0")
        offset = -0.1 * 0.045 * visual_scale(MODEL)
        np.testing.assert_allclose(
            disc, triad @ _tz(offset), atol=1e-9
        )  # IK truth: flange on its target
        within[code] = bool(np.all((cell.q >= lower - 1e-10) & (cell.q <= upper + 1e-10)))
        material = _object_data(window, f"{root}/arm/visuals/link_2_1")["materials"][0]
        channels = [(material["color"] >> shift) & 0xFF for shift in (16, 8, 0)]
        np.testing.assert_allclose(channels, 255 * np.array(SOLUTION_COLORS[code]), atol=1.0)
        if within[code]:
            assert material["opacity"] == 1.0 and cell.state in ("within_limits", "nearest")
        else:
            assert (
                material["opacity"] == pytest.approx(OUTSIDE_LIMITS_OPACITY)
                and cell.state == "outside_limits"
            )
    candidates = [c for c in scene.cells.values() if within[c.topology]]
    nearest = min(candidates, key=lambda c: np.linalg.norm(c.q - previous))
    assert [c.topology for c in scene.cells.values() if c.state == "nearest"] == [nearest.topology]
    assert f"/meshcat/ik/solution_{nearest.topology}/nearest_plate" in paths
    assert sum(p.endswith("/nearest_plate") for p in paths) == 1


def test_ik_view_of_an_unreachable_pose_keeps_eight_labelled_empty_cells():
    target = transform_from_xyz_rpy([2.0, 0.0, 0.5], [0, 0, 0])
    result = solve_ik(MODEL, target)
    window = RecordingWindow()
    scene = draw_ik_solutions(window.visualizer(), MODEL, result, target)
    assert {c.state for c in scene.cells.values()} == {"missing"}
    assert all("unreachable" in c.note for c in scene.cells.values())
    paths = window.object_paths()
    assert not [p for p in paths if "/arm/" in p]
    assert all(f"/meshcat/ik/solution_{code}/label" in paths for code in TOPOLOGIES)


def test_ik_view_marks_the_violated_joints():
    q = np.array([0.2, 0.3, 1.2, 0.0, 1.0, 0.0])
    target = forward_kinematics_dh(MODEL, q) @ transform_from_xyz_rpy([0, 0, 0], [np.pi, 0, 0])
    result = solve_ik(MODEL, target)
    window = RecordingWindow()
    scene = draw_ik_solutions(window.visualizer(), MODEL, result, target)
    lower, upper = MODEL.joint_limits()
    outside = [c for c in scene.cells.values() if c.state == "outside_limits"]
    assert outside, "this pose has solutions beyond the joint limits"
    for cell in outside:
        violated = [
            i + 1 for i in range(6) if not lower[i] - 1e-10 <= cell.q[i] <= upper[i] + 1e-10
        ]
        assert cell.note == "outside limits: joint " + ", ".join(map(str, violated))


@pytest.mark.parametrize("reachable", [True, False])
def test_ik_view_labels_give_the_joint_angles_and_stay_on_screen_apart_from_each_other_and_the_arms(
    reachable,
):
    from powerball_pin.visualization.ik_view import _label_lines

    target = forward_kinematics_dh(MODEL, Q)
    if (
        not reachable
    ):  # long reasons ("unreachable: the wrist centre is ...") must wrap, not widen the cards
        target[:3, 3] = [0.3, 0.1, 0.9]
    result = solve_ik(MODEL, target, previous=Q + 0.03)
    window = RecordingWindow()
    scene = draw_ik_solutions(window.visualizer(), MODEL, result, target)
    camera = scene.camera
    boxes = {}
    _, right, up = camera.axes
    for name, (centre, height, width_px, height_px) in scene.labels.items():
        width = height * width_px / height_px
        corners = [
            centre + sx * 0.5 * width * right + sy * 0.5 * height * up
            for sx in (-1, 1)
            for sy in (-1, 1)
        ]
        pixels = camera.pixels(corners)
        boxes[name] = (*pixels.min(axis=0), *pixels.max(axis=0))
        x0, y0, x1, y1 = boxes[name]
        assert 0 <= x0 and x1 <= 1280 and 0 <= y0 and y1 <= 800, (
            f"label {name} leaves the screen: {boxes[name]}"
        )
    names = list(boxes)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            (ax0, ay0, ax1, ay1), (bx0, by0, bx1, by1) = boxes[a], boxes[b]
            assert ax1 <= bx0 or bx1 <= ax0 or ay1 <= by0 or by1 <= ay0, (
                f"labels {a} and {b} overlap"
            )
    for code, cell in scene.cells.items():
        lines = _label_lines(code, cell.note, cell.q)
        assert " ".join(lines[3:len(lines) - (2 if cell.q is not None else 0)]) == cell.note
        if cell.q is None:
            assert not reachable and "unreachable" in cell.note
            continue
        assert lines[-2] == "q1-3 " + " ".join(f"{v:+.2f}" for v in cell.q[:3])
        assert lines[-1] == "q4-6 " + " ".join(f"{v:+.2f}" for v in cell.q[3:]) + " rad"
        # no label covers any arm's joints (projected link origins) or its target triad
        from powerball_pin.model.kinematics import Kinematics

        kinematics = Kinematics(MODEL)
        joints = camera.pixels(
            kinematics.joint_placements(cell.q)[:, :3, 3] + cell.transform_world_to_scene[:3, 3]
        )
        triad = camera.pixels((cell.transform_world_to_scene @ target)[None, :3, 3])
        for x, y in np.vstack([joints, triad]):
            for name, (x0, y0, x1, y1) in boxes.items():
                assert not (x0 < x < x1 and y0 < y < y1), f"label {name} covers arm {code}"
    assert window.properties("/Axes") == {"visible": False}


def test_ik_view_of_a_general_6r_arm_draws_every_solution_found():
    """A general arm's branch codes (g01..g16) are drawn: one cell per solution found, each on its
    target."""
    from powerball_pin.model.robot_model import DHJoint, RobotModel

    rng = np.random.default_rng(3)
    joints = tuple(DHJoint(f"joint_{i + 1}", rng.uniform(-np.pi, np.pi), rng.uniform(-0.3, 0.3),
                           rng.uniform(0.05, 0.4), rng.uniform(-np.pi, np.pi), -np.pi, np.pi, 1.0)
                   for i in range(6))
    model = RobotModel("random_6r", joints)
    q = rng.uniform(-np.pi, np.pi, 6)
    target = forward_kinematics_dh(model, q)
    result = solve_ik(model, target)
    assert result.geometry_class == "general" and len(result.all_solutions) >= 1
    window = RecordingWindow()
    scene = draw_ik_solutions(window.visualizer(), model, result, target)
    assert set(scene.cells) == {s.topology for s in result.all_solutions}
    for code, cell in scene.cells.items():
        assert cell.q is not None and code.startswith("g")
        np.testing.assert_allclose(forward_kinematics_dh(model, cell.q), target, atol=1e-9)
    assert len({cell.color for cell in scene.cells.values()}) == len(scene.cells)
