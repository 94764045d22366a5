"""MJCF (issue 29 item 3): position actuators within the joint limits, ``base`` / ``tool0`` sites,
and no placeholder mass in gravity: MuJoCo's ``qfrc_bias`` at rest equals Pinocchio's
``computeGeneralizedGravity`` on the URDF to 1e-9 N m; a position actuator holds the arm at a
target inside the limits under gravity (MuJoCo's own simulation)."""

from __future__ import annotations

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")
pin = pytest.importorskip("pinocchio")

from powerball_pin import default_model  # noqa: E402
from powerball_pin.export import mjcf_from_model  # noqa: E402
from powerball_pin.export.mjcf import BOUND_MASS  # noqa: E402
from powerball_pin.model.kinematics import Kinematics  # noqa: E402
from powerball_pin.model.urdf import urdf_from_model  # noqa: E402


@pytest.fixture(scope="module")
def compiled():
    model = default_model()
    return model, mujoco.MjModel.from_xml_string(mjcf_from_model(model).xml)


def test_gravity_is_pinocchios_to_a_nanonewton_metre(compiled):
    model, mj_model = compiled
    assert not np.any(mj_model.body_mass == BOUND_MASS)  # no placeholder body
    pin_model = pin.buildModelFromXML(urdf_from_model(model))
    pin_data, data = pin_model.createData(), mujoco.MjData(mj_model)
    dofs = [mj_model.joint(name).dofadr[0] for name in model.joint_names]
    addresses = [mj_model.joint(name).qposadr[0] for name in model.joint_names]
    worst = 0.0
    for q in model.random_configurations(200, np.random.default_rng(11)):
        data.qpos[addresses], data.qvel[:] = q, 0.0
        mujoco.mj_forward(mj_model, data)
        gravity = pin.computeGeneralizedGravity(pin_model, pin_data, q)
        worst = max(worst, float(np.max(np.abs(data.qfrc_bias[dofs] - gravity))))
    assert worst < 1e-9
    assert float(np.max(np.abs(gravity))) > 1.0  # the check is on real torques, not zeros


def test_actuators_follow_the_joint_limits_and_efforts(compiled):
    model, mj_model = compiled
    assert mj_model.nu == model.dof
    for joint in model.joints:
        actuator = mj_model.actuator(joint.name)
        assert mj_model.actuator_trnid[actuator.id, 0] == mj_model.joint(joint.name).id
        np.testing.assert_array_equal(mj_model.actuator_ctrlrange[actuator.id],
                                      [joint.lower, joint.upper])
        np.testing.assert_array_equal(mj_model.actuator_forcerange[actuator.id],
                                      [-joint.effort, joint.effort])


def test_sites_base_and_tool0_are_the_frames(compiled):
    model, mj_model = compiled
    data = mujoco.MjData(mj_model)
    kinematics = Kinematics(model)
    addresses = [mj_model.joint(name).qposadr[0] for name in model.joint_names]
    for q in model.random_configurations(20, np.random.default_rng(12)):
        data.qpos[addresses] = q
        mujoco.mj_kinematics(mj_model, data)
        for name in ("base", "tool0"):
            site = mj_model.site(name).id
            truth = kinematics.transform_frame_to_world(q, name)
            np.testing.assert_allclose(data.site_xpos[site], truth[:3, 3], atol=1e-12)
            np.testing.assert_allclose(data.site_xmat[site].reshape(3, 3), truth[:3, :3],
                                       atol=1e-12)


def test_position_actuators_hold_a_target_under_gravity(compiled):
    model, mj_model = compiled
    data = mujoco.MjData(mj_model)
    target = np.array([0.3, 0.6, -0.8, 0.4, 0.9, -0.2])
    addresses = [mj_model.joint(name).qposadr[0] for name in model.joint_names]
    data.ctrl[:] = target
    for _ in range(4000):  # 8 s at MuJoCo's default 2 ms step
        mujoco.mj_step(mj_model, data)
    # steady state: kp (q_target - q) = gravity, so the sag is gravity / kp (< 0.1 rad by design)
    assert np.max(np.abs(data.qpos[addresses] - target)) < 0.02
    assert np.max(np.abs(data.qvel)) < 1e-3


def test_a_model_without_masses_still_compiles_with_its_note():
    model = default_model().with_inertials((None,) * 6)
    exported = mjcf_from_model(model)
    mujoco.MjModel.from_xml_string(exported.xml)
    assert any("placeholders" in note for note in exported.notes)
