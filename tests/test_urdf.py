"""The generated URDF: checked-in files are current, yourdfpy validates, Pinocchio loads."""

from __future__ import annotations

import numpy as np
import pytest
import yourdfpy
from conftest import DATA_DIR, REPO_ROOT, perturbed_model

from powerball_pin import Kinematics, forward_kinematics_dh, load_model, urdf_from_model
from powerball_pin.model.urdf import dh_origin

MODEL_FILES = sorted(DATA_DIR.glob("*.yaml"))


@pytest.mark.parametrize("model_file", MODEL_FILES, ids=lambda p: p.stem)
def test_checked_in_urdf_is_current(model_file):
    checked_in = REPO_ROOT / "urdf" / f"{model_file.stem}.urdf"
    assert checked_in.exists(), f"run: powerball urdf --model {model_file} -o {checked_in}"
    assert checked_in.read_text() == urdf_from_model(load_model(model_file)), (
        f"{checked_in} is stale; regenerate with: powerball urdf --model {model_file} -o "
        f"{checked_in}"
    )


def _load_yourdfpy(text, tmp_path):
    path = tmp_path / "robot.urdf"
    path.write_text(text)
    return yourdfpy.URDF.load(str(path), build_scene_graph=True, load_meshes=False)


def test_urdf_round_trips_through_yourdfpy(nominal_model, tmp_path):
    rng = np.random.default_rng(11)
    model = perturbed_model(nominal_model, rng)
    robot = _load_yourdfpy(urdf_from_model(model), tmp_path)
    assert robot.validate()
    assert robot.actuated_joint_names == model.joint_names
    for joint, dh_joint in zip(robot.robot.joints[1:7], model.joints, strict=True):
        assert joint.type == "revolute"
        assert joint.limit.lower == dh_joint.lower and joint.limit.upper == dh_joint.upper
        assert joint.limit.velocity == dh_joint.velocity
    for q in model.random_configurations(20, rng):
        robot.update_cfg(q)
        for frame in ("dh_flange", "tool", "marker_1"):
            np.testing.assert_allclose(
                robot.get_transform(frame, "world"),
                forward_kinematics_dh(model, q, frame),
                atol=1e-12,
            )
    rewritten = _load_yourdfpy(robot.write_xml_string().decode(), tmp_path)
    assert rewritten.actuated_joint_names == model.joint_names


def test_urdf_numbers_at_full_precision(nominal_model):
    text = urdf_from_model(nominal_model)
    assert repr(nominal_model.joints[0].upper) in text
    assert repr(-np.pi / 2) in text


def test_dh_origin_composes_to_eq_4_1():
    from powerball_pin.model.dh_kinematics import dh_transform
    from powerball_pin.model.transforms import transform_from_xyz_rpy

    for theta, d, a, alpha in np.random.default_rng(3).uniform(-2, 2, (20, 4)):
        np.testing.assert_allclose(transform_from_xyz_rpy(*dh_origin(theta, d, a, alpha)),
                                   dh_transform(theta, d, a, alpha), atol=1e-15)


def test_visual_geometry_present(nominal_model):
    kinematics = Kinematics(nominal_model)
    robot_text = kinematics.urdf
    assert robot_text.count("<cylinder") >= 8
    assert 'name="link_orange"' in robot_text
