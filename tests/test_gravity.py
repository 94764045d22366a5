"""Gravity torques and deflection: the NumPy recursion against Pinocchio's
computeGeneralizedGravity."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import random_transform

from powerball_pin.model.dh_kinematics import forward_kinematics_dh, joint_frame_transforms
from powerball_pin.model.gravity import (
    GRAVITY,
    deflected_configuration,
    gravity_torques,
    lumped_mass_inertials,
    with_lumped_mass_inertials,
)
from powerball_pin.model.robot_model import Inertial
from powerball_pin.model.urdf import urdf_from_model


def loaded_model(model, rng, beta=True, base=True):
    """Random link masses and centres of mass, a payload, small betas and a random base."""
    inertials = tuple(
        Inertial(float(rng.uniform(0.3, 5.0)), tuple(rng.uniform(-0.15, 0.15, 3)))
        for _ in model.joints
    )
    loaded = model.with_inertials(inertials).with_payload(
        Inertial(1.2, tuple(rng.uniform(-0.05, 0.1, 3)))
    )
    if beta:
        loaded = loaded.with_betas(rng.uniform(-0.02, 0.02, model.dof))
    if base:
        loaded = loaded.with_base(random_transform(rng))
    return loaded


def pinocchio_gravity(model, q):
    pin_model = pin.buildModelFromXML(urdf_from_model(model))
    data = pin_model.createData()
    return np.array([pin.computeGeneralizedGravity(pin_model, data, qk) for qk in np.atleast_2d(q)])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_gravity_torques_equal_pinocchio(nominal_model, seed):
    rng = np.random.default_rng(seed)
    model = loaded_model(nominal_model, rng)
    q = model.random_configurations(300, rng)
    expected = pinocchio_gravity(model, q)
    assert np.abs(expected).max() > 10.0  # a real load, not a trivially zero comparison
    np.testing.assert_allclose(gravity_torques(model, q), expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(gravity_torques(model, q[0]), expected[0], rtol=0, atol=1e-12)


def test_gravity_torques_of_a_second_arm(ur5_model):
    rng = np.random.default_rng(5)
    model = loaded_model(ur5_model, rng)
    q = model.random_configurations(100, rng)
    np.testing.assert_allclose(
        gravity_torques(model, q), pinocchio_gravity(model, q), rtol=0, atol=1e-12
    )


def test_gravity_is_the_gradient_of_potential_energy(nominal_model):
    """Independent of Pinocchio: g = dV/dq with V = GRAVITY * sum m c_z, by central differences."""
    rng = np.random.default_rng(7)
    model = loaded_model(nominal_model, rng)

    def potential(q):
        frames = joint_frame_transforms(model, q)[0]  # DH frames 0..6 in the world
        bodies = [(frames[i + 1], joint.inertial) for i, joint in enumerate(model.joints)]
        bodies.append((frames[-1], model.payload))
        return GRAVITY * sum(
            body.mass * (pose[:3, :3] @ body.com + pose[:3, 3])[2] for pose, body in bodies
        )

    for q in model.random_configurations(5, rng):
        step = 1e-6
        numeric = np.array(
            [(potential(q + step * e) - potential(q - step * e)) / (2 * step) for e in np.eye(6)]
        )
        np.testing.assert_allclose(gravity_torques(model, q), numeric, atol=1e-6)


def test_massless_model_has_no_torque_and_no_deflection(nominal_model):
    q = nominal_model.random_configurations(10, np.random.default_rng(0))
    assert not nominal_model.with_inertials((None,) * 6).has_inertials
    np.testing.assert_array_equal(
        gravity_torques(nominal_model.with_inertials((None,) * 6), q), np.zeros((10, 6))
    )
    np.testing.assert_array_equal(deflected_configuration(nominal_model, q), q)


def test_deflection_sags_with_positive_compliance(nominal_model):
    """Arm stretched out horizontally: joint 2 holds it, and a compliant joint 2 lets the flange
    drop."""
    model = with_lumped_mass_inertials(nominal_model).with_compliances([0, 1e-4, 0, 0, 0, 0])
    q = np.array([0.0, np.pi / 2, -np.pi / 2, 0.0, 0.0, 0.0])
    torque = gravity_torques(model, q)
    q_eff = deflected_configuration(model, q)
    np.testing.assert_allclose(q_eff, q - model.compliances() * torque, rtol=0, atol=0)
    drop = forward_kinematics_dh(model, q)[2, 3] - forward_kinematics_dh(model, q_eff)[2, 3]
    assert drop > 0.0, f"flange rose by {-drop} m"


def test_lumped_masses_follow_the_dh_lengths(nominal_model):
    inertials = lumped_mass_inertials(nominal_model, linear_density=10.0)
    for joint, inertial in zip(nominal_model.joints, inertials, strict=True):
        assert inertial.mass == pytest.approx(10.0 * (abs(joint.d) + abs(joint.a)))
    # link 2 of the Powerball is the 350 mm upper arm along x_2: its com is half way back along x_2
    np.testing.assert_allclose(inertials[1].com, (-0.175, 0.0, 0.0), atol=1e-15)
    model = nominal_model.with_inertials(inertials)
    q = model.random_configurations(50, np.random.default_rng(3))
    np.testing.assert_allclose(
        gravity_torques(model, q), pinocchio_gravity(model, q), rtol=0, atol=1e-12
    )


def test_batch_of_ten_thousand(nominal_model):
    rng = np.random.default_rng(4)
    model = loaded_model(nominal_model, rng)
    q = model.random_configurations(10_000, rng)
    torques = gravity_torques(model, q)
    assert torques.shape == (10_000, 6)
    np.testing.assert_allclose(
        torques[::997], pinocchio_gravity(model, q[::997]), rtol=0, atol=1e-12
    )
