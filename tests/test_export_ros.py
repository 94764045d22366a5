"""ROS package: the URDF loads in Pinocchio and yourdfpy with the model's limits; MoveIt limits file."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest
import yaml
import yourdfpy
from conftest import perturbed_model

from powerball_pin.export import CameraFrame, write_ros_package
from powerball_pin.model.dh_kinematics import forward_kinematics_dh
from powerball_pin.model.transforms import transform_from_xyz_rpy


@pytest.fixture()
def calibrated(nominal_model):
    return perturbed_model(nominal_model, np.random.default_rng(4))


def test_package_layout_and_urdf_loads_with_model_limits(calibrated, tmp_path):
    camera = CameraFrame(transform_from_xyz_rpy([1.0, 0.5, 1.8], [0.1, 0.2, 0.3]), parent="base_link")
    files = write_ros_package(calibrated, tmp_path / "pkg", camera=camera)
    root = tmp_path / "pkg"
    names = sorted(str(p.relative_to(root)) for p in files)
    assert names == sorted([
        "package.xml", "CMakeLists.txt", "urdf/schunk_powerball_lwa4p.urdf", "config/dh_parameters.yaml",
        "config/joint_limits.yaml", "launch/display.launch.py",
    ])
    urdf_path = root / "urdf" / "schunk_powerball_lwa4p.urdf"
    lower, upper = calibrated.joint_limits()
    velocity = calibrated.velocity_limits()

    pin_model = pin.buildModelFromUrdf(str(urdf_path))
    assert [pin_model.names[i] for i in range(1, pin_model.njoints)] == calibrated.joint_names
    np.testing.assert_array_equal(pin_model.lowerPositionLimit, lower)
    np.testing.assert_array_equal(pin_model.upperPositionLimit, upper)
    np.testing.assert_array_equal(pin_model.velocityLimit, velocity)
    data = pin_model.createData()
    q = calibrated.random_configurations(50, np.random.default_rng(1))
    truth = forward_kinematics_dh(calibrated, q)
    for qk, tk in zip(q, truth, strict=True):
        pin.framesForwardKinematics(pin_model, data, qk)
        np.testing.assert_allclose(data.oMf[pin_model.getFrameId("flange")].homogeneous, tk, atol=1e-12)
    camera_pose = data.oMf[pin_model.getFrameId("camera")].homogeneous
    np.testing.assert_allclose(camera_pose, calibrated.transform_base_to_world @ camera.transform_camera_to_parent,
                               atol=1e-12)

    robot = yourdfpy.URDF.load(str(urdf_path), load_meshes=False, build_scene_graph=True)
    assert robot.actuated_joint_names == calibrated.joint_names
    for joint in calibrated.joints:
        limit = robot.joint_map[joint.name].limit
        assert (limit.lower, limit.upper, limit.velocity) == (joint.lower, joint.upper, joint.velocity)
    robot.update_cfg(q[0])
    np.testing.assert_allclose(robot.get_transform("flange", "world"), truth[0], atol=1e-12)
    assert {"camera", "tool", "marker_1"} <= set(robot.link_map)

    limits = yaml.safe_load((root / "config" / "joint_limits.yaml").read_text())["joint_limits"]
    assert list(limits) == calibrated.joint_names
    for joint in calibrated.joints:
        entry = limits[joint.name]
        assert entry["has_velocity_limits"] is True and entry["max_velocity"] == joint.velocity
        assert entry["has_position_limits"] is True
        assert (entry["min_position"], entry["max_position"]) == (joint.lower, joint.upper)
        assert entry["has_acceleration_limits"] is False

    dh = yaml.safe_load((root / "config" / "dh_parameters.yaml").read_text())
    np.testing.assert_array_equal([[j[k] for k in ("theta_offset", "d", "a", "alpha")] for j in dh["joints"]],
                                  calibrated.dh_table())
    np.testing.assert_array_equal(dh["transform_base_to_world"], calibrated.transform_base_to_world)


def test_package_xml_format_3_and_ament_cmake(nominal_model, tmp_path):
    write_ros_package(nominal_model, tmp_path / "pkg", maintainer="A. Engineer", email="a@example.org")
    package = ET.parse(tmp_path / "pkg" / "package.xml").getroot()
    assert package.get("format") == "3"
    assert package.findtext("name") == "schunk_powerball_lwa4p_description"
    assert package.find("maintainer").get("email") == "a@example.org"
    assert package.findtext("buildtool_depend") == "ament_cmake"
    assert package.find("export").findtext("build_type") == "ament_cmake"
    cmake = (tmp_path / "pkg" / "CMakeLists.txt").read_text()
    assert "project(schunk_powerball_lwa4p_description" in cmake and "ament_package()" in cmake
    launch = (tmp_path / "pkg" / "launch" / "display.launch.py").read_text()
    compile(launch, "display.launch.py", "exec")


def test_refuses_bad_name_and_non_empty_directory(nominal_model, tmp_path):
    with pytest.raises(ValueError, match="REP 144"):
        write_ros_package(nominal_model, tmp_path / "a", package_name="Powerball-Description")
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "keep.txt").write_text("mine")
    with pytest.raises(ValueError, match="is not empty"):
        write_ros_package(nominal_model, tmp_path / "b")
    write_ros_package(nominal_model, tmp_path / "b", overwrite=True)
    # one output-directory policy (issue 16 item 6): --force replaces the directory whole, no stale files
    assert not (tmp_path / "b" / "keep.txt").exists() and (tmp_path / "b" / "package.xml").is_file()
