"""Joint-angle harmonic errors in the model: file key, q_eff, NumPy FK against Pinocchio, the
deflected Jacobian and the IK compensation (issue 23, item 4)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_transform
from test_gravity import loaded_model

from powerball_pin import Kinematics, forward_kinematics_dh
from powerball_pin.ik.compensation import compensate_deflection, solve_ik_compensated
from powerball_pin.model.gravity import deflected_configuration, gravity_torques
from powerball_pin.model.joint_harmonics import harmonic_error
from powerball_pin.model.model_file import model_from_dict, model_to_dict
from powerball_pin.model.model_file_values import ModelFileError
from powerball_pin.model.perturbation import perturbed_model
from powerball_pin.model.robot_model import FixedFrame

HARMONICS = np.array(
    [[2e-4, -1e-4], [0.0, 0.0], [-3e-4, 1.5e-4], [8e-4, 5e-4], [0.0, -4e-4], [1e-4, 2e-4]]
)
"""(s_j, c_j) per joint, rad: 0.2-1 mrad, the size of a harmonic drive's eccentricity error."""
COMPLIANCE = 1.0 / np.array([2e4, 1.2e4, 1.5e4, 8e3, 6e3, 4e3])


def harmonic_model(nominal_model, rng):
    """A calibrated-size arm with masses, a payload, a tool, compliance and harmonics."""
    tool = FixedFrame("tool", "dh_flange", random_transform(rng, 0.1))
    model = loaded_model(perturbed_model(nominal_model, rng).with_frames((tool,)), rng)
    return model.with_compliances(COMPLIANCE).with_harmonics(HARMONICS)


def test_model_file_key_round_trip_units_and_checks(nominal_model):
    data = model_to_dict(nominal_model)
    data["joints"][3]["harmonic_sin"] = "0.05 deg"
    data["joints"][3]["harmonic_cos"] = "-120 arcsec"
    model = model_from_dict(data)
    np.testing.assert_allclose(
        model.harmonics()[3], [np.radians(0.05), -np.radians(120 / 3600)], rtol=1e-15
    )
    assert not model.harmonics()[[0, 1, 2, 4, 5]].any()
    assert model_from_dict(model_to_dict(model)).joints == model.joints  # rad, read back equal
    assert "harmonic_sin" not in model_to_dict(nominal_model)["joints"][0]  # default 0: absent
    data["joints"][3]["harmonic_sin"] = 2.0  # 2 "rad": degrees written as radians
    with pytest.raises(ModelFileError, match=r"joints\[3\]\.harmonic_sin: .*looks like degrees"):
        model_from_dict(data)
    data["joints"][3]["harmonic_sin"] = "1 mm"
    with pytest.raises(ModelFileError, match=r"joints\[3\]\.harmonic_sin: unit 'mm'"):
        model_from_dict(data)
    with pytest.raises(ValueError, match=r"harmonics must have shape \(6, 2\)"):
        nominal_model.with_harmonics(np.zeros(6))


def test_harmonic_fk_equals_pinocchio_at_q_eff(nominal_model):
    """The NumPy chain at q_eff = q + h(q) - C g(q) equals Pinocchio's deflected FK to 1e-12."""
    rng = np.random.default_rng(3)
    model = harmonic_model(nominal_model, rng)
    kinematics = Kinematics(model)
    q = model.random_configurations(300, rng)
    q_eff = deflected_configuration(model, q)
    expected = q - COMPLIANCE * gravity_torques(model, q) + harmonic_error(HARMONICS, q)
    np.testing.assert_allclose(q_eff, expected, rtol=0, atol=1e-15)
    np.testing.assert_allclose(  # both paths agree on q_eff itself
        np.array([kinematics.deflected_configuration(qk) for qk in q]), q_eff, rtol=0, atol=1e-13
    )
    tool = model.transform_frame_to_flange("tool")
    numpy_fk = forward_kinematics_dh(model, q_eff) @ tool
    pinocchio_fk = kinematics.transforms_frame_to_world(q, "tool", deflected=True)
    np.testing.assert_allclose(pinocchio_fk, numpy_fk, rtol=0, atol=1e-12)
    # the harmonics move the tool by a measurable amount (not a test that cannot fail)
    without = Kinematics(model.with_harmonics(np.zeros((6, 2))))
    moved = np.linalg.norm(
        without.transforms_frame_to_world(q, "tool", deflected=True)[:, :3, 3]
        - pinocchio_fk[:, :3, 3], axis=1)
    assert moved.max() > 2e-4


def test_deflected_jacobian_with_harmonics_against_finite_differences(nominal_model):
    rng = np.random.default_rng(4)
    model = harmonic_model(nominal_model, rng)
    kinematics = Kinematics(model)
    step = 1e-6
    for q in model.random_configurations(5, rng):
        jacobian = kinematics.frame_jacobian(q, "tool", reference="local_world_aligned",
                                             deflected=True)
        numeric = np.empty((3, 6))
        for j in range(6):
            dq = np.zeros(6)
            dq[j] = step
            numeric[:, j] = (
                kinematics.transform_frame_to_world(q + dq, "tool", deflected=True)[:3, 3]
                - kinematics.transform_frame_to_world(q - dq, "tool", deflected=True)[:3, 3]
            ) / (2 * step)
        np.testing.assert_allclose(jacobian[:3], numeric, rtol=0, atol=1e-8)


def test_compensation_inverts_harmonics_and_compliance(nominal_model):
    rng = np.random.default_rng(5)
    model = harmonic_model(nominal_model, rng)
    q = model.random_configurations(500, rng)
    q_commanded = compensate_deflection(model, q)
    np.testing.assert_allclose(deflected_configuration(model, q_commanded), q, rtol=0, atol=1e-13)
    harmonic_only = nominal_model.with_harmonics(HARMONICS)  # no compliance, no masses
    q_harmonic = compensate_deflection(harmonic_only, q)
    np.testing.assert_allclose(q_harmonic + harmonic_error(HARMONICS, q_harmonic), q, rtol=0,
                               atol=1e-13)
    assert np.abs(q_harmonic - q).max() > 5e-4  # the correction is the harmonic's size


def test_ik_round_trip_with_harmonics_to_1e_10(nominal_model):
    """Target -> IK under load and harmonics -> commanded q -> Pinocchio FK at q_eff: the target."""
    rng = np.random.default_rng(6)
    model = harmonic_model(nominal_model, rng)
    kinematics = Kinematics(model)
    checked = 0
    for q_true in model.random_configurations(4, rng):
        target = kinematics.transform_frame_to_world(q_true, "tool", deflected=True)
        for solution in solve_ik_compensated(model, target, "tool", previous=q_true,
                                             kinematics=kinematics):
            reached = kinematics.transform_frame_to_world(solution.q_commanded, "tool",
                                                          deflected=True)
            assert np.abs(reached[:3, 3] - target[:3, 3]).max() < 1e-10
            assert np.abs(reached[:3, :3] - target[:3, :3]).max() < 1e-10
            assert solution.position_error < 1e-10 and solution.rotation_error < 1e-10
            checked += 1
    assert checked >= 4
