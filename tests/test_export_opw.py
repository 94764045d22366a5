"""OPW parameters: an independent OPW forward chain in the test against our DH FK."""

from __future__ import annotations

import math

import numpy as np
import pytest

from powerball_pin.export import OPWNotRepresentableError, opw_from_yaml, opw_parameters, opw_yaml
from powerball_pin.model.dh_kinematics import forward_kinematics_dh
from powerball_pin.model.transforms import rotation_angle_between, transform_from_xyz_rpy


def _rz(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _ry(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])


def _translate(x, y, z):
    transform = np.eye(4)
    transform[:3, 3] = (x, y, z)
    return transform


def opw_chain(params, q):
    """The OPW arm as the paper draws it (zero pose upright, axes z, y, y, z, y, z), link by link.

    Joint angles follow opw_kinematics: q_opw = sign_correction * q - offset.
    """
    t = [s * qi - o for s, qi, o in zip(params.sign_corrections, q, params.offsets, strict=True)]
    return (
        _rz(t[0]) @ _translate(params.a1, params.b, params.c1)
        @ _ry(t[1]) @ _translate(0, 0, params.c2)
        @ _ry(t[2]) @ _translate(params.a2, 0, params.c3)
        @ _rz(t[3]) @ _ry(t[4]) @ _rz(t[5]) @ _translate(0, 0, params.c4)
    )


def _flange_errors(model, params, q):
    truth = forward_kinematics_dh(model, q)
    opw = np.array([params.transform_opw_base_to_world @ opw_chain(params, qk) @ params.transform_flange_to_opw_tool
                    for qk in q])
    position = np.linalg.norm(truth[:, :3, 3] - opw[:, :3, 3], axis=1)
    angle = rotation_angle_between(truth[:, :3, :3], opw[:, :3, :3])
    return position.max(), angle.max()


def test_nominal_powerball_parameters_and_flange_poses(nominal_model):
    params = opw_parameters(nominal_model)
    # Table 4.1 read as OPW: shoulder 205 mm, upper arm 350 mm, forearm 305 mm, flange 75 mm, no offsets
    geometric = params.geometric()
    expected = {"a1": 0.0, "a2": 0.0, "b": 0.0, "c1": 0.205, "c2": 0.350, "c3": 0.305, "c4": 0.075}
    for name, value in expected.items():
        assert geometric[name] == pytest.approx(value, abs=1e-12), name
    np.testing.assert_allclose(params.offsets, 0.0, atol=1e-12)
    assert params.sign_corrections == (1, 1, -1, 1, -1, 1)
    # the documented mapping: OPW base = DH frame 0, OPW tool = flange
    np.testing.assert_allclose(params.transform_opw_base_to_world, np.eye(4), atol=1e-15)
    np.testing.assert_allclose(params.transform_flange_to_opw_tool, np.eye(4), atol=1e-12)
    q = nominal_model.random_configurations(1000, np.random.default_rng(11))
    position, angle = _flange_errors(nominal_model, params, q)
    assert position < 1e-12 and angle < 1e-12


def test_written_yaml_gives_the_same_flange_poses(nominal_model):
    text = opw_yaml(opw_parameters(nominal_model), nominal_model.name)
    assert "opw_kinematics_geometric_parameters" in text and "opw_kinematics_joint_sign_corrections" in text
    params = opw_from_yaml(text)
    q = nominal_model.random_configurations(200, np.random.default_rng(12))
    assert max(_flange_errors(nominal_model, params, q)) < 1e-12


def _opw_type_variant(model):
    """Still ortho-parallel with a spherical wrist, but with every OPW offset non-zero and flipped axes."""
    table = model.dh_table()
    table[0] = (0.4, 0.3, 0.05, math.pi / 2)       # theta offset, shoulder offset a1, axis 2 reversed
    table[2, 1:3] = (0.02, 0.03)                   # lateral offset b, elbow offset a2
    table[5, 3] = 0.7                              # flange tilted about x: a tool rotation
    return model.with_dh_table(table).with_base(transform_from_xyz_rpy([0.3, -0.2, 0.1], [0.2, -0.1, 1.0]))


def test_general_opw_type_arm_with_base_and_tilted_flange(nominal_model):
    model = _opw_type_variant(nominal_model)
    params = opw_parameters(model)
    assert params.a1 != 0 and params.b != 0 and params.a2 != 0
    assert not np.allclose(params.transform_flange_to_opw_tool, np.eye(4))
    np.testing.assert_allclose(params.transform_flange_to_opw_tool[:3, 3], 0.0, atol=1e-15)
    q = model.random_configurations(1000, np.random.default_rng(13))
    position, angle = _flange_errors(model, params, q)
    assert position < 1e-12 and angle < 1e-12


@pytest.mark.parametrize(
    ("row", "column", "delta", "message"),
    [
        (4, 2, 0.02, "wrist not spherical: axes 5 and 6 miss each other by 20 mm"),
        (1, 3, 1e-4, "axes 2 and 3 are not parallel"),
        (3, 3, 2e-3, "axes 4 and 5 are not perpendicular"),
        (5, 2, 0.01, "flange origin is 10 mm off axis 6"),
    ],
)
def test_unrepresentable_models_say_what_breaks(nominal_model, row, column, delta, message):
    table = nominal_model.dh_table()
    table[row, column] += delta
    with pytest.raises(OPWNotRepresentableError, match=message):
        opw_parameters(nominal_model.with_dh_table(table))


def test_ur5_is_refused(ur5_model):
    with pytest.raises(OPWNotRepresentableError) as info:
        opw_parameters(ur5_model)
    assert any("axes 3 and 4 are not perpendicular" in p for p in info.value.problems)
    assert any("wrist not spherical" in p for p in info.value.problems)


def test_approximate_calibrated_model_lists_what_was_dropped(nominal_model):
    rng = np.random.default_rng(21)
    table = nominal_model.dh_table()
    table[:, [0, 3]] += rng.uniform(-2e-4, 2e-4, (6, 2))   # a calibration's small angle offsets
    table[:, [1, 2]] += rng.uniform(-2e-4, 2e-4, (6, 2))   # and sub-millimetre length offsets
    model = nominal_model.with_dh_table(table)
    with pytest.raises(OPWNotRepresentableError):
        opw_parameters(model)
    params = opw_parameters(model, approximate=True)
    assert params.approximate
    assert any("resulting flange error" in d for d in params.dropped)
    assert len(params.dropped) >= 2
    q = model.random_configurations(500, np.random.default_rng(22))
    position, angle = _flange_errors(model, params, q)
    # nearest, not exact: sub-millimetre for offsets of 0.2 mm / 0.01 deg, but not zero
    assert 1e-7 < position < 2e-3 and angle < math.radians(0.1)


def test_approximate_is_better_than_ignoring_the_calibration():
    """The nearest OPW set of a calibrated arm must beat the nominal OPW set on the calibrated FK."""
    from powerball_pin.export.opw import flange_error
    from powerball_pin.model.model_file import default_model
    from powerball_pin.model.perturbation import perturbed_model

    nominal = default_model()
    calibrated = perturbed_model(nominal, np.random.default_rng(11), 0.002, np.radians(0.3),
                                 distribution="uniform")
    q = calibrated.random_configurations(1000, np.random.default_rng(12))
    approximate = flange_error(calibrated, opw_parameters(calibrated, approximate=True), q)
    baseline = flange_error(calibrated, opw_parameters(nominal), q)
    assert approximate[0] < 0.8 * baseline[0] and approximate[1] < baseline[1]
