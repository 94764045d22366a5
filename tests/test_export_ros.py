"""ROS package: the URDF loads in Pinocchio and yourdfpy with the model's limits; MoveIt limits
file."""

from __future__ import annotations

import ast
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml
import yourdfpy
from conftest import perturbed_model
from lxml import etree

from powerball_pin.export import CameraFrame, write_ros_package
from powerball_pin.export.ros_package import MOCK_HARDWARE
from powerball_pin.model.dh_kinematics import forward_kinematics_dh
from powerball_pin.model.transforms import transform_from_xyz_rpy


@pytest.fixture()
def calibrated(nominal_model):
    return perturbed_model(nominal_model, np.random.default_rng(4))


def test_package_layout_and_urdf_loads_with_model_limits(calibrated, tmp_path):
    camera = CameraFrame(
        transform_from_xyz_rpy([1.0, 0.5, 1.8], [0.1, 0.2, 0.3]), parent="base_link"
    )
    files = write_ros_package(calibrated, tmp_path / "pkg", camera=camera)
    root = tmp_path / "pkg"
    names = sorted(str(p.relative_to(root)) for p in files)
    assert names == sorted(
        [
            "package.xml",
            "CMakeLists.txt",
            "urdf/schunk_powerball_lwa4p.urdf",
            "config/dh_parameters.yaml",
            "config/joint_limits.yaml",
            "launch/display.launch.py",
            "rviz/display.rviz",
        ]
    )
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
        np.testing.assert_allclose(
            data.oMf[pin_model.getFrameId("dh_flange")].homogeneous, tk, atol=1e-12
        )
    camera_pose = data.oMf[pin_model.getFrameId("camera")].homogeneous
    np.testing.assert_allclose(
        camera_pose,
        calibrated.transform_base_to_world @ camera.transform_camera_to_parent,
        atol=1e-12,
    )

    robot = yourdfpy.URDF.load(str(urdf_path), load_meshes=False, build_scene_graph=True)
    assert robot.actuated_joint_names == calibrated.joint_names
    for joint in calibrated.joints:
        limit = robot.joint_map[joint.name].limit
        assert (limit.lower, limit.upper, limit.velocity) == (
            joint.lower,
            joint.upper,
            joint.velocity,
        )
    robot.update_cfg(q[0])
    np.testing.assert_allclose(robot.get_transform("dh_flange", "world"), truth[0], atol=1e-12)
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
    np.testing.assert_array_equal(
        [[j[k] for k in ("theta_offset", "d", "a", "alpha")] for j in dh["joints"]],
        calibrated.dh_table(),
    )
    np.testing.assert_array_equal(dh["transform_base_to_world"], calibrated.transform_base_to_world)


SCHEMA = Path(__file__).parent / "data" / "package_format3_constraints.xsd"


def _package_xml_errors(path):
    schema = etree.XMLSchema(etree.parse(str(SCHEMA)))
    schema.validate(etree.parse(str(path)))
    return [str(error) for error in schema.error_log]


def test_package_xml_format_3_and_ament_cmake(nominal_model, tmp_path):
    write_ros_package(
        nominal_model,
        tmp_path / "lwa4p_description",
        maintainer="A. Engineer",
        email="a@example.org",
    )
    root = tmp_path / "lwa4p_description"
    assert _package_xml_errors(root / "package.xml") == []
    package = ET.parse(root / "package.xml").getroot()
    assert package.get("format") == "3"
    assert package.findtext("name") == "lwa4p_description"  # named after its directory
    assert package.find("maintainer").get("email") == "a@example.org"
    assert package.findtext("buildtool_depend") == "ament_cmake"
    assert package.find("export").findtext("build_type") == "ament_cmake"
    cmake = (root / "CMakeLists.txt").read_text()
    assert "project(lwa4p_description" in cmake and "ament_package()" in cmake
    installed = cmake.split("install(DIRECTORY ")[1].split(" DESTINATION")[0].split()
    assert sorted(installed) == sorted(p.name for p in root.iterdir() if p.is_dir())


def test_the_schema_check_can_fail(nominal_model, tmp_path):
    write_ros_package(nominal_model, tmp_path / "pkg")
    path = tmp_path / "pkg" / "package.xml"
    path.write_text(path.read_text().replace("<version>0.1.0</version>", "<version>1.0</version>")
                    .replace(' email="maintainer@example.com"', ""))
    errors = _package_xml_errors(path)
    assert any("version" in e for e in errors) and any("email" in e for e in errors)


def _launch_dependencies(text):
    """Top-level packages the launch file imports, and the ``package=`` of every launched Node (by
    ast)."""
    tree = ast.parse(text)
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            imported.add(node.module.split(".")[0])
        elif isinstance(node, ast.Import):
            imported.update(alias.name.split(".")[0] for alias in node.names)
    launched = {
        keyword.value.value
        for node in ast.walk(tree)
        if isinstance(node, ast.Call)
        for keyword in node.keywords
        if keyword.arg == "package" and isinstance(keyword.value, ast.Constant)
    }
    return imported - set(sys.stdlib_module_names), launched


def test_launch_file_uses_only_declared_packages_and_the_shipped_rviz_config(
    nominal_model, tmp_path
):
    write_ros_package(nominal_model, tmp_path / "arm_description")
    root = tmp_path / "arm_description"
    text = (root / "launch" / "display.launch.py").read_text()
    imported, launched = _launch_dependencies(text)
    assert imported == {"ament_index_python", "launch", "launch_ros"}
    assert launched == {"robot_state_publisher", "joint_state_publisher_gui", "rviz2"}
    package = ET.parse(root / "package.xml").getroot()
    declared = {element.text for element in package.findall("exec_depend")}
    assert imported | launched <= declared
    assert 'get_package_share_directory("arm_description")' in text
    assert '"rviz", "display.rviz"' in text and '"-d"' in text
    rviz = yaml.safe_load((root / "rviz" / "display.rviz").read_text())
    manager = rviz["Visualization Manager"]
    classes = {display["Class"] for display in manager["Displays"]}
    assert {"rviz_default_plugins/RobotModel", "rviz_default_plugins/TF"} <= classes
    robot_display = next(
        d for d in manager["Displays"] if d["Class"] == "rviz_default_plugins/RobotModel"
    )
    assert (
        robot_display["Description Topic"]["Value"] == "/robot_description"
    )  # what robot_state_publisher sends
    urdf = ET.parse(next((root / "urdf").glob("*.urdf"))).getroot()
    links = {link.get("name") for link in urdf.findall("link")}
    children = {joint.find("child").get("link") for joint in urdf.findall("joint")}
    assert manager["Global Options"]["Fixed Frame"] in links - children  # the URDF's root link


def test_ros2_control_block_is_optional_and_follows_the_model(nominal_model, tmp_path):
    write_ros_package(nominal_model, tmp_path / "plain")
    urdf = next((tmp_path / "plain" / "urdf").glob("*.urdf")).read_text()
    assert "ros2_control" not in urdf
    assert "hardware_interface" not in (tmp_path / "plain" / "package.xml").read_text()
    write_ros_package(nominal_model, tmp_path / "controlled", ros2_control=MOCK_HARDWARE)
    root = tmp_path / "controlled"
    robot = ET.parse(next((root / "urdf").glob("*.urdf"))).getroot()
    (block,) = robot.findall("ros2_control")
    assert (
        block.get("type") == "system"
        and block.findtext("hardware/plugin") == "mock_components/GenericSystem"
    )
    assert [j.get("name") for j in block.findall("joint")] == nominal_model.joint_names
    for joint, element in zip(nominal_model.joints, block.findall("joint"), strict=True):
        command = element.find("command_interface")
        assert command.get("name") == "position"
        limits = {param.get("name"): float(param.text) for param in command.findall("param")}
        assert limits == {"min": joint.lower, "max": joint.upper}
        assert [s.get("name") for s in element.findall("state_interface")] == [
            "position",
            "velocity",
        ]
    assert _package_xml_errors(root / "package.xml") == []
    assert "<exec_depend>hardware_interface</exec_depend>" in (root / "package.xml").read_text()
    # the block does not disturb the kinematics
    pin_model = pin.buildModelFromUrdf(str(next((root / "urdf").glob("*.urdf"))))
    assert pin_model.nq == 6


def test_package_directory_is_named_after_the_package(nominal_model, tmp_path):
    files = write_ros_package(nominal_model, tmp_path / "src", package_name="lwa4p_description")
    assert files[0] == tmp_path / "src" / "lwa4p_description" / "package.xml"
    files = write_ros_package(nominal_model, tmp_path / "ws" / "my_arm", package_name="my_arm")
    assert files[0] == tmp_path / "ws" / "my_arm" / "package.xml"
    with pytest.raises(ValueError, match="not a ROS package name"):
        write_ros_package(nominal_model, tmp_path / "My-Arm")


def test_refuses_bad_name_and_non_empty_directory(nominal_model, tmp_path):
    with pytest.raises(ValueError, match="REP 144"):
        write_ros_package(nominal_model, tmp_path / "a", package_name="Powerball-Description")
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "keep.txt").write_text("mine")
    with pytest.raises(ValueError, match="is not empty"):
        write_ros_package(nominal_model, tmp_path / "b")
    write_ros_package(nominal_model, tmp_path / "b", overwrite=True)
    # one output-directory policy (issue 16 item 6): --force replaces the directory whole, no stale
    # files
    assert not (tmp_path / "b" / "keep.txt").exists() and (tmp_path / "b" / "package.xml").is_file()


def test_cli_default_plugin_is_the_exporters():
    from powerball_pin.cli import export_command

    assert export_command.MOCK_HARDWARE == MOCK_HARDWARE


def test_calibrated_package_from_a_calibration_report_has_camera_and_marker_frames(
    calibrated, tmp_path, capsys
):
    """powerball calibrate's report.json gives the camera (transform_world_to_camera) and the
    estimated markers."""
    import json

    from powerball_pin.cli import main
    from powerball_pin.model.model_file import save_model
    from powerball_pin.model.transforms import invert_transform

    markers = {"marker_1": [0.07, 0.02, 0.09], "marker_2": [-0.03, 0.05, 0.07]}
    world_to_camera = transform_from_xyz_rpy([0.4, -1.8, 0.9], [1.45, 0.05, 0.25])
    report = {
        "format": "powerball-calibration-report",
        "transform_world_to_camera": world_to_camera.tolist(),
        "marker_offsets_in_flange": markers,
        "start": {"marker_offsets_in_flange": {"marker_1": [0, 0, 0], "marker_2": [0, 0, 0]}},
    }
    (tmp_path / "report.json").write_text(json.dumps(report))
    save_model(calibrated, tmp_path / "model_calibrated.yaml")
    assert (
        main(
            [
                "export",
                "ros-package",
                "--model",
                str(tmp_path / "model_calibrated.yaml"),
                "--with-camera",
                str(tmp_path / "report.json"),
                "--with-markers",
                str(tmp_path / "report.json"),
                "-o",
                str(tmp_path / "src" / "lwa4p_description"),
            ]
        )
        == 0
    )
    urdf_path = next((tmp_path / "src" / "lwa4p_description" / "urdf").glob("*.urdf"))
    robot = yourdfpy.URDF.load(str(urdf_path), load_meshes=False, build_scene_graph=True)
    q = np.array([0.3, -0.5, 0.7, 0.2, 0.9, -0.4])
    robot.update_cfg(q)
    flange = forward_kinematics_dh(calibrated, q[None])[0]
    for name, offset in markers.items():
        np.testing.assert_allclose(
            robot.get_transform(name, "world")[:3, 3],
            flange[:3, :3] @ offset + flange[:3, 3],
            atol=1e-12,
        )
    np.testing.assert_allclose(
        robot.get_transform("camera", "world"), invert_transform(world_to_camera), atol=1e-12
    )
    capsys.readouterr()
    assert main(["export", "urdf", "--with-markers", str(tmp_path / "model_calibrated.yaml"),
                 "-o", str(tmp_path / "x.urdf")]) == 2
    assert "no marker_offsets_in_flange" in capsys.readouterr().err
