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
    opw = np.array(
        [
            params.transform_opw_base_to_world
            @ opw_chain(params, qk)
            @ params.transform_flange_to_opw_tool
            for qk in q
        ]
    )
    position = np.linalg.norm(truth[:, :3, 3] - opw[:, :3, 3], axis=1)
    angle = rotation_angle_between(truth[:, :3, :3], opw[:, :3, :3])
    return position.max(), angle.max()


def test_nominal_powerball_parameters_and_flange_poses(nominal_model):
    params = opw_parameters(nominal_model)
    # Table 4.1 read as OPW: shoulder 205 mm, upper arm 350 mm, forearm 305 mm, flange 75 mm, no
    # offsets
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
    assert (
        "opw_kinematics_geometric_parameters" in text
        and "opw_kinematics_joint_sign_corrections" in text
    )
    params = opw_from_yaml(text)
    q = nominal_model.random_configurations(200, np.random.default_rng(12))
    assert max(_flange_errors(nominal_model, params, q)) < 1e-12


def _opw_type_variant(model):
    """Still ortho-parallel with a spherical wrist, but with every OPW offset non-zero and flipped
    axes."""
    table = model.dh_table()
    table[0] = (0.4, 0.3, 0.05, math.pi / 2)  # theta offset, shoulder offset a1, axis 2 reversed
    table[2, 1:3] = (0.02, 0.03)  # lateral offset b, elbow offset a2
    table[5, 3] = 0.7  # flange tilted about x: a tool rotation
    return model.with_dh_table(table).with_base(
        transform_from_xyz_rpy([0.3, -0.2, 0.1], [0.2, -0.1, 1.0])
    )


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
    assert any("opw_kinematics_* keys alone" in d for d in params.dropped)
    assert any("with transform_opw_base_to_world" in d for d in params.dropped)
    q = model.random_configurations(500, np.random.default_rng(22))
    position, angle = _flange_errors(model, params, q)
    # nearest, not exact: sub-millimetre for offsets of 0.2 mm / 0.01 deg, but not zero
    assert 1e-7 < position < 2e-3 and angle < math.radians(0.1)


def _py_opw_flange_poses(params, q):
    """Flange poses in the OPW base from py-opw-kinematics (an independent OPW implementation), keys
    only."""
    from py_opw_kinematics import KinematicModel, Robot

    kinematic_model = KinematicModel(**params.geometric(), offsets=tuple(params.offsets),
                                     flip_axes=tuple(s < 0 for s in params.sign_corrections))
    return Robot(kinematic_model, degrees=False).batch_forward(q).as_matrix()


def test_py_opw_kinematics_convention_matches_the_paper_chain():
    """Conventions first: py-opw-kinematics' FK equals the chain drawn in the paper (flips = sign
    -1, offsets)."""
    from powerball_pin.export.opw import OPWParameters

    rng = np.random.default_rng(5)
    params = OPWParameters(
        a1=0.1,
        a2=-0.05,
        b=0.02,
        c1=0.4,
        c2=0.5,
        c3=0.45,
        c4=0.09,
        offsets=tuple(rng.uniform(-1, 1, 6)),
        sign_corrections=(1, -1, 1, -1, 1, -1),
    )
    q = rng.uniform(-2, 2, (50, 6))
    chain = np.array([opw_chain(params, qk) for qk in q])
    np.testing.assert_allclose(_py_opw_flange_poses(params, q), chain, atol=1e-12)


def _keys_only_errors(model, params, q):
    """Flange error of the file's opw_kinematics_* keys alone, by py-opw-kinematics, against our DH
    FK."""
    truth = forward_kinematics_dh(
        model, q
    )  # the model's base is the world here (DH frame 0 = OPW base)
    opw = _py_opw_flange_poses(params, q)
    return (np.linalg.norm(truth[:, :3, 3] - opw[:, :3, 3], axis=1).max(),
            rotation_angle_between(truth[:, :3, :3], opw[:, :3, :3]).max())


@pytest.mark.parametrize("seed", [11, 3])
def test_approximate_fit_fixes_the_gauge_so_the_keys_alone_stay_within_millimetres(tmp_path, seed):
    """A demo-like calibrated arm (2 mm, 0.3 deg on every DH value): c1 and c4 stay at the arm's,
    not metres off."""
    from powerball_pin.export.opw import write_opw
    from powerball_pin.model.model_file import default_model
    from powerball_pin.model.perturbation import perturbed_model

    nominal = default_model()
    calibrated = perturbed_model(nominal, np.random.default_rng(seed), length_error=0.002,
                                 angle_error=np.radians(0.3))
    path = tmp_path / "opw.yaml"
    write_opw(calibrated, path, approximate=True, rng=np.random.default_rng(seed + 1))
    params = opw_from_yaml(path.read_text())
    assert params.c1 == pytest.approx(0.205, abs=0.005) and params.c4 == pytest.approx(
        0.075, abs=0.005
    )
    assert params.c2 == pytest.approx(0.350, abs=0.005) and params.c3 == pytest.approx(
        0.305, abs=0.005
    )
    np.testing.assert_allclose(params.offsets, 0.0, atol=np.radians(1.0))
    q = calibrated.random_configurations(
        200, np.random.default_rng(seed + 1)
    )  # the export's check set
    keys_position, keys_angle = _keys_only_errors(calibrated, params, q)
    assert keys_position < 0.010 and keys_angle < np.radians(
        1.5
    )  # millimetres, not the 16.7 m of issue 16
    # the file's stated errors are what py-opw-kinematics and the independent chain give (6 digits
    # in the file)
    np.testing.assert_allclose((keys_position, keys_angle), params.keys_only_error, rtol=1e-5)
    np.testing.assert_allclose(_flange_errors(calibrated, params, q), params.error, rtol=1e-5)
    weight = 0.3  # metres per radian, as in the fit
    assert (
        params.error[0] + weight * params.error[1]
        <= params.keys_only_error[0] + weight * params.keys_only_error[1]
    )
    text = path.read_text()
    assert "flange_error_keys_only" in text and "flange_error_with_transforms" in text
    # the corrections hold only what OPW cannot: no z shift of base or tool (c1, c4 hold those)
    assert abs(params.transform_opw_base_to_world[2, 3]) < 1e-12
    assert abs(params.transform_flange_to_opw_tool[2, 3]) < 1e-12


def test_approximate_fit_with_corrections_is_exact_where_the_geometry_allows(nominal_model):
    """Calibration changes OPW + base/tool corrections can hold (joint offsets, lengths, a tilted
    shifted flange): the keys alone are millimetres off (the flange offset), with the corrections
    far below any held-out error."""
    rng = np.random.default_rng(8)
    table = nominal_model.dh_table()
    table[:, 0] += rng.uniform(-0.005, 0.005, 6)  # joint zero offsets
    table[[0, 1, 2, 3, 5], 1] += rng.uniform(
        -0.002, 0.002, 5
    )  # d1 (c1), d2 + d3 (b), d4 (c3), d6 (c4)
    table[1, 2] += 0.0015  # a2 (c2)
    table[5, 2] += 0.002  # a6: flange 2 mm off axis 6
    table[5, 3] += 0.004  # alpha6: flange tilted 0.23 deg
    model = nominal_model.with_dh_table(table)
    params = opw_parameters(model, approximate=True)
    q = model.random_configurations(400, np.random.default_rng(9))
    position, angle = _flange_errors(model, params, q)
    assert position < 1e-6 and angle < 1e-6
    keys_position, _ = _keys_only_errors(model, params, q)
    assert 1e-3 < keys_position < 4e-3


def test_approximate_is_better_than_ignoring_the_calibration():
    """The nearest OPW set of a calibrated arm must beat the nominal OPW set on the calibrated FK.
    """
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


def test_strict_opw_refuses_a_hayati_beta_and_approximate_states_the_error(nominal_model):
    """A beta on joint 2 tilts axis 3 out of parallel with axis 2: strict OPW names it, approximate
    fits it."""
    model = nominal_model.with_betas([0, math.radians(0.05), 0, 0, 0, 0])
    with pytest.raises(OPWNotRepresentableError, match="axes 2 and 3 are not parallel"):
        opw_parameters(model)
    params = opw_parameters(model, approximate=True)
    assert params.approximate and params.dropped
    position, _ = _flange_errors(
        model, params, model.random_configurations(300, np.random.default_rng(5))
    )
    assert 1e-7 < position < 2e-3
