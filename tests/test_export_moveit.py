"""MoveIt 2 configuration of ``write_ros_package(moveit=True)`` (issue 29 item 2), checked by its
consumers' parsers: the SRDF against a RelaxNG schema of the SRDF structure (lxml; srdfdom is not
on PyPI) with every link and joint resolved in the package's URDF (yourdfpy); the YAML files
parse; the launch file compiles and names only files of the package; the never-colliding pairs
stay apart on configurations the export never saw (Pinocchio + coal on the package's URDF file);
the OPW keys in kinematics.yaml reproduce tool0 through the OPW paper's forward kinematics
(written here from Brandstoetter et al. 2014, not the package's).
"""

from __future__ import annotations

import ast
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import yaml

pin = pytest.importorskip("pinocchio")
yourdfpy = pytest.importorskip("yourdfpy")
etree = pytest.importorskip("lxml.etree")

from powerball_pin import default_model, load_model  # noqa: E402
from powerball_pin.cli import main  # noqa: E402
from powerball_pin.data import bundled_models  # noqa: E402
from powerball_pin.export import write_ros_package  # noqa: E402

SCHEMA = Path(__file__).parent / "data" / "srdf_structure.rng"
SAMPLES = 1500  # export side (the default is 10,000; scripts/check_collision_pairs.py checks 1e5)


@pytest.fixture(scope="module")
def package(tmp_path_factory):
    root = tmp_path_factory.mktemp("ws") / "lwa4p_moveit"
    write_ros_package(default_model(), root, moveit=True, collision_samples=SAMPLES)
    return root


def _srdf(root: Path):
    return etree.parse(str(next((root / "config").glob("*.srdf"))))


def _urdf(root: Path):
    return yourdfpy.URDF.load(str(next((root / "urdf").glob("*.urdf"))), load_meshes=False,
                              build_scene_graph=False)


def test_srdf_is_valid_and_names_only_what_the_urdf_has(package):
    srdf = _srdf(package)
    schema = etree.RelaxNG(etree.parse(str(SCHEMA)))
    assert schema.validate(srdf), schema.error_log
    urdf = _urdf(package)
    root = srdf.getroot()
    assert root.get("name") == urdf.robot.name
    links, joints = set(urdf.link_map), set(urdf.joint_map)
    chain = root.find("group[@name='manipulator']/chain")
    assert (chain.get("base_link"), chain.get("tip_link")) == ("base_link", "tool0")
    end_effector = root.find("end_effector")
    assert end_effector.get("parent_group") == "manipulator" and end_effector.get(
        "parent_link") in links
    home = {j.get("name"): float(j.get("value")) for j in root.findall("group_state/joint")}
    assert set(home) == {j.name for j in urdf.robot.joints if j.type == "revolute"}
    for name, value in home.items():
        limit = urdf.joint_map[name].limit
        assert limit.lower <= value <= limit.upper
    pairs = root.findall("disable_collisions")
    assert {p.get("reason") for p in pairs} == {"Adjacent", "Always", "Never"}
    for pair in pairs:
        assert {pair.get("link1"), pair.get("link2")} <= links
    assert all(j in joints for j in home)


def test_the_schema_rejects_a_broken_srdf(package):
    srdf = _srdf(package)
    srdf.getroot().find("group/chain").attrib.pop("tip_link")
    assert not etree.RelaxNG(etree.parse(str(SCHEMA))).validate(srdf)


def _link_geometry(root: Path):
    path = next((root / "urdf").glob("*.urdf"))
    model = pin.buildModelFromUrdf(str(path))
    collision = pin.buildGeomFromUrdf(model, str(path), pin.GeometryType.COLLISION)
    links = [model.frames[g.parentFrame].name for g in collision.geometryObjects]
    return model, collision, links


def test_never_colliding_pairs_stay_apart_and_the_others_do_collide(package):
    disabled = {(p.get("link1"), p.get("link2")): p.get("reason")
                for p in _srdf(package).getroot().findall("disable_collisions")}
    model, collision, links = _link_geometry(package)
    pairs = [(i, j) for i in range(len(links)) for j in range(i + 1, len(links))
             if links[i] != links[j]]
    for i, j in pairs:
        collision.addCollisionPair(pin.CollisionPair(i, j))
    data, geometry_data = model.createData(), pin.GeometryData(collision)
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    configurations = np.random.default_rng(2026).uniform(lower, upper, (4000, model.nq))
    hits: dict[tuple[str, str], int] = {}
    for q in configurations:
        pin.computeCollisions(model, data, collision, geometry_data, q, False)
        touching = {(links[pairs[k][0]], links[pairs[k][1]])
                    for k, result in enumerate(geometry_data.collisionResults)
                    if result.isCollision()}
        for key in touching:  # per link pair and configuration
            hits[key] = hits.get(key, 0) + 1
    never = [pair for pair, reason in disabled.items() if reason == "Never"]
    assert len(never) >= 5
    for pair in never:
        assert hits.get(pair, 0) + hits.get(pair[::-1], 0) == 0, pair
    for pair, reason in disabled.items():
        if reason == "Always":
            assert hits.get(pair, 0) == len(configurations), pair
    checked = {tuple(sorted(p)) for p in disabled}
    still_checked = {tuple(sorted(p)) for p in hits} - checked
    assert still_checked  # e.g. the flange against the forearm when the wrist folds


def _opw_tool(params: dict, q: np.ndarray) -> np.ndarray:
    """OPW forward kinematics (Brandstoetter et al. 2014, eqs. of the zero-pose geometry)."""
    g = params["opw_kinematics_geometric_parameters"]
    q = np.asarray(params["opw_kinematics_joint_sign_corrections"]) * q - np.asarray(
        params["opw_kinematics_joint_offsets"])
    k, psi3 = math.hypot(g["a2"], g["c3"]), math.atan2(g["a2"], g["c3"])

    def rz(t):
        return np.array([[math.cos(t), -math.sin(t), 0], [math.sin(t), math.cos(t), 0], [0, 0, 1]])

    def ry(t):
        return np.array([[math.cos(t), 0, math.sin(t)], [0, 1, 0], [-math.sin(t), 0, math.cos(t)]])

    inner = np.array([g["a1"] + g["c2"] * math.sin(q[1]) + k * math.sin(q[1] + q[2] + psi3), g["b"],
                      g["c2"] * math.cos(q[1]) + k * math.cos(q[1] + q[2] + psi3)])
    centre = rz(q[0]) @ inner + np.array([0, 0, g["c1"]])
    rotation = rz(q[0]) @ ry(q[1] + q[2]) @ rz(q[3]) @ ry(q[4]) @ rz(q[5])
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = rotation, centre + g["c4"] * rotation[:, 2]
    return pose


def test_opw_keys_give_tool0_in_base_link(package):
    kinematics = yaml.safe_load((package / "config" / "kinematics.yaml").read_text())["manipulator"]
    plugin = "moveit_opw_kinematics_plugin/MoveItOPWKinematicsPlugin"
    assert kinematics["kinematics_solver"] == plugin
    model, _, _ = _link_geometry(package)
    data = model.createData()
    base, tool = model.getFrameId("base_link"), model.getFrameId("tool0")
    for q in np.random.default_rng(3).uniform(model.lowerPositionLimit,
                                               model.upperPositionLimit, (50, 6)):
        pin.framesForwardKinematics(model, data, q)
        truth = (data.oMf[base].inverse() * data.oMf[tool]).homogeneous
        np.testing.assert_allclose(_opw_tool(kinematics, q), truth, atol=1e-9)


def test_yaml_and_launch_files_hang_together(package):
    urdf = _urdf(package)
    revolute = [j.name for j in urdf.robot.joints if j.type == "revolute"]
    controllers = yaml.safe_load((package / "config" / "ros2_controllers.yaml").read_text())
    manager = controllers["controller_manager"]["ros__parameters"]
    assert manager["arm_controller"]["type"] == \
        "joint_trajectory_controller/JointTrajectoryController"
    assert controllers["arm_controller"]["ros__parameters"]["joints"] == revolute
    moveit = yaml.safe_load((package / "config" / "moveit_controllers.yaml").read_text())
    assert moveit["moveit_simple_controller_manager"]["arm_controller"]["joints"] == revolute
    limits = yaml.safe_load((package / "config" / "joint_limits.yaml").read_text())
    assert set(limits["joint_limits"]) == set(revolute)
    hardware = ET.parse(next((package / "urdf").glob("*.urdf"))).getroot().find(
        "ros2_control/hardware/plugin")
    assert hardware.text == "mock_components/GenericSystem"
    text = (package / "launch" / "control.launch.py").read_text()
    tree = ast.parse(text)
    strings = {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)
               and isinstance(n.value, str)}
    assert {"ros2_control_node", "spawner", "arm_controller", "joint_state_broadcaster",
            "ros2_controllers.yaml"} <= strings
    assert (package / "config" / "ros2_controllers.yaml").exists()
    declared = {e.text for e in ET.parse(package / "package.xml").getroot().findall("exec_depend")}
    assert {"controller_manager", "joint_trajectory_controller", "robot_state_publisher",
            "moveit_opw_kinematics_plugin"} <= declared


def test_a_non_opw_arm_gets_kdl(tmp_path):
    ur10 = load_model(bundled_models()["ur10"])
    write_ros_package(ur10, tmp_path / "ur10_moveit", moveit=True, collision_samples=200)
    kinematics = yaml.safe_load((tmp_path / "ur10_moveit" / "config" / "kinematics.yaml")
                                .read_text())["manipulator"]
    assert kinematics["kinematics_solver"] == "kdl_kinematics_plugin/KDLKinematicsPlugin"
    assert "opw_kinematics_geometric_parameters" not in kinematics


def test_cli_moveit_is_for_ros_packages_only(tmp_path, capsys):
    assert main(["export", "urdf", "--moveit", "-o", str(tmp_path / "a.urdf")]) == 2
    assert "--moveit applies to the ros-package format only" in capsys.readouterr().err
