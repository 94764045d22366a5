"""MJCF export: MuJoCo FK of the written file against Pinocchio, limits, frames, lazy import."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from conftest import perturbed_model

from powerball_pin.export import mjcf_from_model, write_mjcf
from powerball_pin.export.urdf_export import CameraFrame
from powerball_pin.model.kinematics import Kinematics
from powerball_pin.model.transforms import quaternion_from_rotation, transform_from_xyz_rpy

mujoco = pytest.importorskip("mujoco")


def _mujoco_poses(mj_model, joint_names, q, body):
    """World poses of ``body`` for each configuration, with qpos filled by joint name."""
    data = mujoco.MjData(mj_model)
    addresses = [mj_model.joint(name).qposadr[0] for name in joint_names]
    body_id = mj_model.body(body).id
    poses, quaternions = np.zeros((len(q), 4, 4)), np.zeros((len(q), 4))
    for k, qk in enumerate(q):
        data.qpos[:] = 0.0
        data.qpos[addresses] = qk
        mujoco.mj_kinematics(mj_model, data)
        poses[k, :3, :3] = data.xmat[body_id].reshape(3, 3)
        poses[k, :3, 3] = data.xpos[body_id]
        poses[k, 3, 3] = 1.0
        quaternions[k] = data.xquat[body_id]
    return poses, quaternions


def _check_against_pinocchio(model, path, frames, count=1000, seed=0):
    mj_model = mujoco.MjModel.from_xml_path(str(path))
    kinematics = Kinematics(model)
    q = model.random_configurations(count, np.random.default_rng(seed))
    for frame in frames:
        mj_poses, mj_quaternions = _mujoco_poses(mj_model, model.joint_names, q, frame)
        pin_poses = kinematics.transforms_frame_to_world(q, frame)
        assert np.max(np.abs(mj_poses[:, :3, 3] - pin_poses[:, :3, 3])) < 1e-9, frame
        assert np.max(np.abs(mj_poses[:, :3, :3] - pin_poses[:, :3, :3])) < 1e-9, frame
        # quaternions are defined up to sign: compare |<q_mj, q_pin>| with 1
        pin_quaternions = np.array([quaternion_from_rotation(p[:3, :3]) for p in pin_poses])
        dots = np.abs(np.sum(mj_quaternions * pin_quaternions, axis=1))
        assert np.max(np.abs(dots - 1.0)) < 1e-9, frame
    return mj_model


def test_mjcf_fk_equals_pinocchio_nominal(nominal_model, tmp_path):
    path = tmp_path / "powerball.xml"
    write_mjcf(nominal_model, path)
    mj_model = _check_against_pinocchio(nominal_model, path,
                                        ["dh_flange", "flange", "tool0", "link_3"])
    lower, upper = nominal_model.joint_limits()
    ids = [mj_model.joint(name).id for name in nominal_model.joint_names]
    assert np.all(mj_model.jnt_limited[ids])
    np.testing.assert_array_equal(mj_model.jnt_range[ids, 0], lower)
    np.testing.assert_array_equal(mj_model.jnt_range[ids, 1], upper)
    assert mj_model.nq == 6


def test_mjcf_fk_equals_pinocchio_calibrated_with_frames_and_camera(nominal_model, tmp_path):
    model = perturbed_model(nominal_model, np.random.default_rng(7))
    camera_pose = transform_from_xyz_rpy([1.2, -0.4, 1.5], [0.3, -0.2, 2.0])
    path = tmp_path / "calibrated.xml"
    exported = write_mjcf(model, path, camera=CameraFrame(camera_pose, parent="world"))
    mj_model = _check_against_pinocchio(
        model, path, ["dh_flange", "tool", "marker_1"], count=1000, seed=3
    )
    data = mujoco.MjData(mj_model)
    mujoco.mj_kinematics(mj_model, data)
    camera = mj_model.body("camera").id
    np.testing.assert_allclose(data.xpos[camera], camera_pose[:3, 3], atol=1e-12)
    np.testing.assert_allclose(data.xmat[camera].reshape(3, 3), camera_pose[:3, :3], atol=1e-12)
    for site in ("dh_flange", "tool", "marker_1", "camera"):
        assert mj_model.site(site).bodyid[0] == mj_model.body(site).id
    assert any("velocity limits" in note for note in exported.notes)


def test_mjcf_without_frames_drops_marker_bodies(nominal_model):
    model = perturbed_model(nominal_model, np.random.default_rng(2))
    xml = mjcf_from_model(model, include_frames=False).xml
    mj_model = mujoco.MjModel.from_xml_string(xml)
    names = {mj_model.body(i).name for i in range(mj_model.nbody)}
    assert "flange" in names and "tool" not in names and "marker_1" not in names


def test_package_imports_and_reports_without_mujoco():
    code = (
        "import sys; sys.modules['mujoco'] = None\n"
        "import powerball_pin.export as e, powerball_pin.cli as c\n"
        "c.build_parser()\n"
        "from powerball_pin import PowerballError, default_model\n"
        "try:\n    e.mjcf_from_model(default_model())\n"
        "except PowerballError as error:\n    print('refused:', error)\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    assert (
        "refused: MJCF export needs the optional 'mjcf' extra: pip install 'powerball-pin[mjcf]'"
        in result.stdout
    )


def test_mjcf_carries_beta_and_the_gravity_of_the_inertials(nominal_model, tmp_path):
    """MuJoCo's own gravity (qfrc_bias at rest) equals ours on the exported inertials, with beta in
    the chain."""
    from powerball_pin.model.gravity import gravity_torques
    from powerball_pin.model.robot_model import Inertial

    model = (
        perturbed_model(nominal_model, np.random.default_rng(8))
        .with_betas([0, 0.01, -0.005, 0, 0, 0])
        .with_payload(Inertial(1.5, (0.01, 0.0, 0.06)))
        .with_compliances([0, 1e-4, 1e-4, 0, 0, 0])
    )
    path = tmp_path / "loaded.xml"
    exported = write_mjcf(model, path)
    mj_model = _check_against_pinocchio(model, path, ["dh_flange", "tool"], count=300, seed=4)
    data = mujoco.MjData(mj_model)
    addresses = [mj_model.joint(name).qposadr[0] for name in model.joint_names]
    dofs = [mj_model.joint(name).dofadr[0] for name in model.joint_names]
    for q in model.random_configurations(50, np.random.default_rng(9)):
        data.qpos[:] = 0.0
        data.qpos[addresses] = q
        data.qvel[:] = 0.0
        mujoco.mj_forward(mj_model, data)
        np.testing.assert_allclose(
            data.qfrc_bias[dofs], gravity_torques(model, q), rtol=0, atol=1e-9
        )
    assert any("masses and centres of mass are the model's" in note for note in exported.notes)
    assert any("compliances (rad/Nm) are not carried" in note for note in exported.notes)
