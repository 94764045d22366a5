"""Hayati beta and deflection through Pinocchio, and the thin single-call paths (issues 11 and 14).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import perturbed_model
from test_gravity import loaded_model

from powerball_pin import Kinematics, forward_kinematics_dh
from powerball_pin.model.dh_kinematics import dh_transform, joint_frame_transforms
from powerball_pin.model.gravity import deflected_configuration
from powerball_pin.model.transforms import rotation_y, transform_from_xyz_rpy


def beta_model(nominal_model, rng):
    """A perturbed arm with beta on every joint (a real misalignment about y, up to 1 degree)."""
    return perturbed_model(nominal_model, rng).with_betas(
        rng.uniform(-0.0175, 0.0175, nominal_model.dof)
    )


def compliant_model(nominal_model, rng):
    stiffness = np.array([2e4, 1.2e4, 1.5e4, 8e3, 6e3, 4e3])  # Nm/rad
    return loaded_model(perturbed_model(nominal_model, rng), rng).with_compliances(1.0 / stiffness)


def test_dh_transform_with_beta_is_eq_4_1_times_ry():
    theta, d, a, alpha, beta = 0.3, 0.2, -0.1, 1.1, 0.02
    ry = np.eye(4)
    ry[:3, :3] = rotation_y(beta)
    np.testing.assert_allclose(
        dh_transform(theta, d, a, alpha, beta),
        dh_transform(theta, d, a, alpha) @ ry,
        rtol=0,
        atol=1e-16,
    )
    # beta = 0 is standard DH bit for bit, in the batch chain too
    q = np.random.default_rng(0).uniform(-2, 2, (20, 6))
    from powerball_pin import default_model

    model = default_model()
    np.testing.assert_array_equal(
        joint_frame_transforms(model, q), joint_frame_transforms(model, q, beta=np.zeros(6))
    )


@pytest.mark.parametrize("seed", [0, 1])
def test_urdf_with_beta_equals_numpy_fk(nominal_model, seed):
    rng = np.random.default_rng(seed)
    model = beta_model(nominal_model, rng)
    kinematics = Kinematics(model)
    q = model.random_configurations(3000, rng)
    for frame in ("dh_flange", "tool", "marker_1"):
        reference = forward_kinematics_dh(model, q, frame=frame)
        assert (
            np.abs(kinematics.transforms_frame_to_world(q, frame=frame) - reference).max() < 1e-12
        ), frame
    # every DH frame: link_{i+1} (joint i+1's frame) sits at DH frame i
    frames = joint_frame_transforms(model, q[:50])
    for k, qk in enumerate(q[:50]):
        placements = kinematics.joint_placements(qk)
        np.testing.assert_allclose(placements[:, :3, 3], frames[k, :-1, :3, 3], rtol=0, atol=1e-12)
        np.testing.assert_allclose(placements[:, :3, 2], frames[k, :-1, :3, 2], rtol=0, atol=1e-12)


def _numeric_jacobian(pose_of, q, step=1e-6):
    """Central differences of a pose function: rows [v; omega] with world axes at the frame origin.
    """
    columns = []
    for e in np.eye(q.size):
        plus, minus = pose_of(q + step * e), pose_of(q - step * e)
        velocity = (plus[:3, 3] - minus[:3, 3]) / (2 * step)
        rotation_rate = (plus[:3, :3] - minus[:3, :3]) / (2 * step) @ pose_of(q)[:3, :3].T
        omega = np.array([rotation_rate[2, 1], rotation_rate[0, 2], rotation_rate[1, 0]])
        columns.append(np.concatenate([velocity, omega]))
    return np.array(columns).T


def test_jacobian_with_beta_matches_central_differences(nominal_model):
    rng = np.random.default_rng(3)
    model = beta_model(nominal_model, rng)
    kinematics = Kinematics(model)
    for q in model.random_configurations(10, rng):
        numeric = _numeric_jacobian(lambda x: forward_kinematics_dh(model, x, frame="tool"), q)
        np.testing.assert_allclose(kinematics.frame_jacobian(q, "tool"), numeric, atol=1e-8)


def test_deflected_fk_is_fk_at_q_minus_c_g(nominal_model):
    rng = np.random.default_rng(4)
    model = compliant_model(nominal_model, rng).with_betas([0, 0.003, 0, 0, 0, 0])
    kinematics = Kinematics(model)
    pin_model = pin.buildModelFromXML(kinematics.urdf)
    pin_data = pin_model.createData()
    q = model.random_configurations(500, rng)
    largest = 0.0
    for qk in q:
        q_eff = qk - model.compliances() * pin.computeGeneralizedGravity(pin_model, pin_data, qk)
        expected = forward_kinematics_dh(model, q_eff, frame="tool")
        np.testing.assert_allclose(
            kinematics.transform_frame_to_world(qk, "tool", deflected=True),
            expected,
            rtol=0,
            atol=1e-12,
        )
        largest = max(
            largest,
            float(
                np.linalg.norm(expected[:3, 3] - forward_kinematics_dh(model, qk, "tool")[:3, 3])
            ),
        )
    assert largest > 1e-4  # the deflection is real (sub-millimetre to millimetres), not a no-op
    np.testing.assert_allclose(
        kinematics.transforms_frame_to_world(q, "tool", deflected=True),
        forward_kinematics_dh(model, deflected_configuration(model, q), frame="tool"),
        rtol=0,
        atol=1e-12,
    )
    np.testing.assert_allclose(
        kinematics.deflected_configuration(q[0]),
        deflected_configuration(model, q[0]),
        rtol=0,
        atol=1e-15,
    )


def test_deflected_jacobian_matches_central_differences(nominal_model):
    rng = np.random.default_rng(5)
    model = compliant_model(nominal_model, rng).with_compliances(
        [1e-3] * 6
    )  # exaggerated, so the term shows
    kinematics = Kinematics(model)
    for q in model.random_configurations(5, rng):
        numeric = _numeric_jacobian(
            lambda x: kinematics.transform_frame_to_world(x, "dh_flange", deflected=True), q
        )
        deflected = kinematics.frame_jacobian(q, deflected=True)
        np.testing.assert_allclose(deflected, numeric, atol=1e-7)
        assert np.abs(deflected - kinematics.frame_jacobian(q)).max() > 1e-4


def test_fast_single_calls_equal_the_reference_paths(nominal_model):
    """10,000 random configurations and frames: thin FK bit-identical (fixed frames of the model
    file, composed in NumPy, to 1e-14 m), thin Jacobian to rounding."""
    rng = np.random.default_rng(6)
    model = perturbed_model(nominal_model, rng).with_betas(rng.uniform(-0.01, 0.01, 6))
    kinematics = Kinematics(model)
    frames = ["dh_flange", "tool", "marker_1", "link_3", "base_link"]
    q = rng.uniform(-4, 4, (10_000, 6))
    for k, qk in enumerate(q):
        frame = frames[k % len(frames)]
        reference = "local" if k % 2 else "local_world_aligned"
        if frame in model.frame_names[1:]:  # composed in NumPy, the reference's from the URDF
            np.testing.assert_allclose(
                kinematics.transform_frame_to_world(qk, frame),
                kinematics.transform_frame_to_world_reference(qk, frame), rtol=0, atol=1e-14,
            )
        else:
            np.testing.assert_array_equal(
                kinematics.transform_frame_to_world(qk, frame),
                kinematics.transform_frame_to_world_reference(qk, frame),
            )
        np.testing.assert_allclose(
            kinematics.frame_jacobian(qk, frame, reference),
            kinematics.frame_jacobian_reference(qk, frame, reference),
            rtol=0,
            atol=1e-14,
        )


def test_single_calls_reject_bad_input(nominal_model):
    kinematics = Kinematics(nominal_model)
    for bad in (
        [0, 0, np.nan, 0, 0, 0],
        [0, np.inf, 0, 0, 0, 0],
        np.array([1e200, 0, 0, 0, 0, -np.inf]),
    ):
        with pytest.raises(ValueError, match="NaN or infinite"):
            kinematics.transform_frame_to_world(bad)
        with pytest.raises(ValueError, match="NaN or infinite"):
            kinematics.frame_jacobian(bad)
    with pytest.raises(ValueError, match="6 joint angles"):
        kinematics.transform_frame_to_world([0, 0, 0])
    with pytest.raises(KeyError, match="unknown frame 'elbow'"):
        kinematics.transform_frame_to_world(np.zeros(6), "elbow")
    with pytest.raises(ValueError, match="reference must be one of"):
        kinematics.frame_jacobian(np.zeros(6), reference="global")
    # huge but finite angles are still angles (the dot-product check overflows, the exact fallback
    # accepts)
    q = np.array([1e200, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(
        kinematics.transform_frame_to_world(q), kinematics.transform_frame_to_world_reference(q)
    )
    # lists and integer arrays go through the conversion path
    np.testing.assert_array_equal(
        kinematics.transform_frame_to_world([0, 1, 0, 0, 0, 0]),
        kinematics.transform_frame_to_world(np.array([0.0, 1, 0, 0, 0, 0])),
    )


def test_gravity_follows_the_world_z_axis_through_the_base(nominal_model):
    """An upside-down base flips every gravity torque."""
    rng = np.random.default_rng(8)
    model = loaded_model(nominal_model, rng, beta=False, base=False)
    flipped = model.with_base(transform_from_xyz_rpy([0, 0, 2.0], [np.pi, 0, 0]))
    upright, hanging = Kinematics(model), Kinematics(flipped)
    for q in model.random_configurations(20, rng):
        np.testing.assert_allclose(
            hanging.gravity_torques(q), -upright.gravity_torques(q), atol=1e-12
        )
