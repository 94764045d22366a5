"""IK deflection compensation: the commanded angles' deflected pose is the target (issue 11)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_transform
from test_gravity import loaded_model

from powerball_pin import Kinematics, forward_kinematics_dh
from powerball_pin.ik import solve_ik
from powerball_pin.ik.compensation import compensate_deflection, solve_ik_compensated
from powerball_pin.model.gravity import deflected_configuration, with_lumped_mass_inertials
from powerball_pin.model.perturbation import perturbed_model
from powerball_pin.model.robot_model import FixedFrame


def calibrated_compliant_model(nominal_model, rng):
    """A calibrated-looking arm with realistic stiffness: DH errors within +-2 mm / +-0.3 deg
    (model/perturbation.py's tolerance draw), a tool, random masses, a payload, a random base.

    That size is the premise of the calibrated-model IK this test relies on to return the
    producing branch (docs/ik.md, "Calibrated models"). With the conftest's gross
    2 cm / 0.1 rad errors the rigid IK (method "refined", before any compensation) misses the
    producing configuration on a few seeds in a hundred (e.g. seed 7: one branch returned, 0.47 rad
    from it) although the compensation itself is exact.
    """
    tool = FixedFrame("tool", "dh_flange", random_transform(rng, 0.1))
    model = loaded_model(perturbed_model(nominal_model, rng).with_frames((tool,)), rng)
    return model.with_compliances(1.0 / np.array([2e4, 1.2e4, 1.5e4, 8e3, 6e3, 4e3]))


def _pose_error(a, b):
    position = float(np.linalg.norm(a[:3, 3] - b[:3, 3]))
    rotation = float(np.linalg.norm(a[:3, :3] - b[:3, :3]))
    return position, rotation


def test_compensation_inverts_the_deflection(nominal_model):
    rng = np.random.default_rng(0)
    model = with_lumped_mass_inertials(nominal_model).with_compliances(
        [0, 1 / 1.2e4, 1 / 1.5e4, 1e-4, 2e-4, 2e-4]
    )
    q = model.random_configurations(2000, rng)
    q_commanded = compensate_deflection(model, q)
    np.testing.assert_allclose(deflected_configuration(model, q_commanded), q, rtol=0, atol=1e-13)
    assert np.abs(q_commanded - q).max() > 1e-5  # the correction is real
    np.testing.assert_allclose(
        compensate_deflection(model, q[3]), q_commanded[3], rtol=0, atol=1e-15
    )
    np.testing.assert_array_equal(
        compensate_deflection(nominal_model, q), q
    )  # no compliance: unchanged


def test_ik_round_trip_under_load_to_1e_10(nominal_model):
    """Target pose -> rigid IK -> compensated command -> deflected FK (Pinocchio) hits the target.
    """
    rng = np.random.default_rng(1)
    model = nominal_model.with_compliances([0, 1 / 1.2e4, 1 / 1.5e4, 1 / 8e3, 1 / 6e3, 1 / 4e3])
    kinematics = Kinematics(model)
    checked = 0
    for q_true in model.random_configurations(40, rng):
        target = forward_kinematics_dh(model, q_true)
        for solution in solve_ik(model, target).solutions:
            q_commanded = compensate_deflection(model, solution.q)
            position, rotation = _pose_error(
                kinematics.transform_frame_to_world(q_commanded, deflected=True), target
            )
            assert position < 1e-10 and rotation < 1e-10
            # without compensation the loaded arm misses by a measurable amount
            checked += 1
    assert checked > 100
    sag = [
        _pose_error(
            kinematics.transform_frame_to_world(q, deflected=True), forward_kinematics_dh(model, q)
        )[0]
        for q in model.random_configurations(40, rng)
    ]
    assert max(sag) > 1e-4


WELL_CONDITIONED = 5e-3
"""Smallest singular value of the flange Jacobian above which the calibrated-model IK finds the
producing configuration (docs/ik.md; below it two seeds can merge, its known limit)."""


@pytest.mark.parametrize("seed", [2, 3, 4, 5])
def test_solve_ik_compensated_with_beta_tool_and_payload(nominal_model, seed):
    rng = np.random.default_rng(seed)
    model = calibrated_compliant_model(nominal_model, rng).with_betas([0, 0.004, -0.002, 0, 0, 0])
    kinematics = Kinematics(model)
    well_conditioned = 0
    for q_true in model.random_configurations(5, rng):
        target = kinematics.transform_frame_to_world(q_true, "tool", deflected=True)
        solutions = solve_ik_compensated(
            model, target, "tool", previous=q_true, kinematics=kinematics
        )
        for solution in solutions:  # every branch returned is exact, whatever the conditioning
            assert solution.position_error < 1e-10 and solution.rotation_error < 1e-10
            reached = kinematics.transform_frame_to_world(
                solution.q_commanded, "tool", deflected=True
            )
            assert max(_pose_error(reached, target)) < 1e-10
            assert solution.within_limits
        jacobian = kinematics.frame_jacobian(
            deflected_configuration(model, q_true), "dh_flange", reference="local_world_aligned"
        )
        if np.linalg.svd(jacobian, compute_uv=False)[-1] < WELL_CONDITIONED:
            continue  # the IK's documented limit: the producing branch may merge with another
        well_conditioned += 1
        assert solutions, "the commanded configuration itself is a solution"
        # the nearest branch is the configuration the target came from
        np.testing.assert_allclose(solutions[0].q_commanded, q_true, atol=1e-8)
    assert well_conditioned >= 3


def test_compensation_refuses_a_buckling_arm(nominal_model):
    model = with_lumped_mass_inertials(nominal_model).with_compliances([0, 1.0, 1.0, 0, 0, 0])
    with pytest.raises(ValueError, match="compliances are too large"):
        compensate_deflection(model, np.array([0, np.pi / 2, -np.pi / 2, 0, 0, 0]))
    with pytest.raises(ValueError, match="NaN or infinite"):
        compensate_deflection(model, [0, np.nan, 0, 0, 0, 0])
