"""load_robot: a pin.RobotWrapper that pink and Pinocchio's MeshcatVisualizer take as they are."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import perturbed_model

from powerball_pin import Kinematics, load_robot
from powerball_pin.model.dh_kinematics import forward_kinematics_dh, joint_frame_transforms
from powerball_pin.model.urdf import transform_tool0_to_flange


@pytest.fixture(scope="module")
def calibrated():
    from powerball_pin import default_model

    return perturbed_model(default_model(), np.random.default_rng(7))


def test_robot_wrapper_has_the_model_visual_and_collision_geometry(calibrated):
    robot = load_robot(calibrated)
    assert isinstance(robot, pin.RobotWrapper)
    assert robot.model.nq == 6 and robot.q0.shape == (6,)
    assert robot.visual_model.ngeoms > robot.collision_model.ngeoms > 6
    assert len(robot.collision_model.collisionPairs) > 0
    q = calibrated.random_configurations(20, np.random.default_rng(3))
    truth = forward_kinematics_dh(calibrated, q)
    for qk, tk in zip(q, truth, strict=True):
        robot.framesForwardKinematics(qk)
        np.testing.assert_allclose(
            robot.data.oMf[robot.model.getFrameId("dh_flange")].homogeneous, tk, atol=1e-12
        )
        pin.updateGeometryPlacements(
            robot.model, robot.data, robot.collision_model, robot.collision_data
        )
        assert np.all(
            np.isfinite([placement.translation for placement in robot.collision_data.oMg])
        )


def test_ros_industrial_base_and_tool0(calibrated):
    """REP 199: base = robot base (z up along axis 1, x forward = DH frame 0), tool0 = flange, z out
    of it."""
    kinematics = Kinematics(calibrated)
    q = calibrated.random_configurations(10, np.random.default_rng(4))
    for qk in q:
        frames = joint_frame_transforms(calibrated, qk[None])[0]
        tool0 = kinematics.transform_frame_to_world(qk, "tool0")
        flange = kinematics.transform_frame_to_world(qk, "dh_flange")
        np.testing.assert_allclose(
            tool0, flange @ transform_tool0_to_flange(calibrated), atol=1e-12
        )
        outward = (
            tool0[:3, 3] - frames[5, :3, 3]
        )  # from DH frame 5 (on axis 6, at the wrist) to the flange
        assert outward @ tool0[:3, 2] > 0.05  # z points out of the flange (d6 = 75 mm)
        np.testing.assert_allclose(kinematics.transform_frame_to_world(qk, "base"),
                                   calibrated.transform_base_to_world, atol=1e-15)
    base_axis_1 = calibrated.transform_base_to_world[:3, :3].T @ frames[0, :3, 2]
    np.testing.assert_allclose(base_axis_1, [0, 0, 1], atol=1e-12)  # base z = axis 1 (up)


def test_tool0_z_points_out_of_the_flange_when_the_dh_axis_points_in(calibrated):
    table = calibrated.dh_table()
    table[5, 1] = -table[5, 1]  # d6 < 0: the DH z axis of the flange points back into the wrist
    flipped = calibrated.with_dh_table(table)
    kinematics = Kinematics(flipped)
    q = np.array([0.1, -0.3, 0.4, 0.2, 0.7, -0.5])
    frames = joint_frame_transforms(flipped, q[None])[0]
    tool0 = kinematics.transform_frame_to_world(q, "tool0")
    assert (tool0[:3, 3] - frames[5, :3, 3]) @ tool0[:3, 2] > 0.05
    np.testing.assert_allclose(tool0[:3, 0], frames[6, :3, 0], atol=1e-12)  # x stays the flange's


def test_pink_solves_a_tool0_task_on_the_wrapper(calibrated):
    pink = pytest.importorskip("pink")
    pytest.importorskip("daqp")
    from pink.tasks import FrameTask

    robot = load_robot(calibrated)
    target_q = np.array([0.3, -0.6, 0.9, 0.4, 0.8, -0.2])
    robot.framesForwardKinematics(target_q)
    target = robot.data.oMf[robot.model.getFrameId("tool0")].copy()
    configuration = pink.Configuration(robot.model, robot.data, target_q + 0.15)
    task = FrameTask("tool0", position_cost=1.0, orientation_cost=0.3)
    task.set_target(target)
    for _ in range(200):
        velocity = pink.solve_ik(configuration, [task], dt=0.05, solver="daqp")
        configuration.integrate_inplace(velocity, 0.05)
    reached = configuration.get_transform_frame_to_world("tool0")
    truth = forward_kinematics_dh(calibrated, configuration.q[None])[0] @ transform_tool0_to_flange(
        calibrated
    )
    np.testing.assert_allclose(reached.homogeneous, truth, atol=1e-12)  # pink's FK is the model's
    assert np.linalg.norm(reached.translation - target.translation) < 1e-4


def test_pinocchio_meshcat_visualizer_via_pink(calibrated):
    pytest.importorskip("pink")
    from pink.visualization import start_meshcat_visualizer

    robot = load_robot(calibrated)
    visualizer = start_meshcat_visualizer(robot, open=False)
    try:
        q = np.array([0.2, -0.4, 0.6, 0.1, 0.5, 0.3])
        visualizer.display(q)
        flange_geometries = [g for g in robot.visual_model.geometryObjects
                             if robot.model.frames[g.parentFrame].name == "dh_flange"]
        assert flange_geometries  # the flange housing is drawn
        robot.forwardKinematics(q)
        for index, geometry in enumerate(robot.visual_model.geometryObjects):
            expected = robot.data.oMi[geometry.parentJoint] * geometry.placement
            np.testing.assert_allclose(
                visualizer.visual_data.oMg[index].homogeneous, expected.homogeneous, atol=1e-12
            )  # the visualizer drew the arm at q
    finally:
        process = getattr(visualizer.viewer.window, "server_proc", None)
        if process is not None:
            process.kill()
            process.wait()
