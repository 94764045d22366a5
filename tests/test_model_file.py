"""The YAML model file: the embedded default, units at the edge, round trips, clear errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from conftest import DATA_DIR, perturbed_model

from powerball_pin import ModelFileError, load_model, model_to_yaml
from powerball_pin.model.model_file import model_from_dict, model_from_yaml


def test_default_is_thesis_table_4_1(nominal_model):
    expected = np.array([
        [0, 0.205, 0, -math.pi / 2],
        [-math.pi / 2, 0, 0.350, math.pi],
        [-math.pi / 2, 0, 0, -math.pi / 2],
        [0, 0.305, 0, math.pi / 2],
        [0, 0, 0, -math.pi / 2],
        [0, 0.075, 0, 0],
    ])
    np.testing.assert_array_equal(nominal_model.dh_table(), expected)
    lower, upper = nominal_model.joint_limits()
    np.testing.assert_allclose(upper, np.radians([170, 110, 155, 170, 140, 170]), rtol=1e-15)
    np.testing.assert_array_equal(lower, -upper)
    np.testing.assert_array_equal(nominal_model.transform_base_to_world, np.eye(4))


def test_round_trip_is_exact(nominal_model):
    model = perturbed_model(nominal_model, np.random.default_rng(7))
    again = model_from_yaml(model_to_yaml(model))
    np.testing.assert_array_equal(again.dh_table(), model.dh_table())
    np.testing.assert_array_equal(again.transform_base_to_world, model.transform_base_to_world)
    np.testing.assert_array_equal(again.joint_limits(), model.joint_limits())
    for frame in model.frame_names:
        np.testing.assert_allclose(
            again.transform_frame_to_flange(frame),
            model.transform_frame_to_flange(frame),
            atol=1e-15,
        )


def test_units_converted_at_the_edge():
    data = _valid_dict()
    data["joints"][0].update(d="205 mm", alpha="-90 deg")
    data["joints"][0]["limits"].update(lower="-3*pi/4", upper="170 deg", velocity="72 deg/s")
    joint = model_from_dict(data).joints[0]
    assert joint.d == pytest.approx(0.205, abs=1e-15)
    assert joint.alpha == pytest.approx(-math.pi / 2, abs=1e-15)
    assert joint.lower == pytest.approx(-3 * math.pi / 4, abs=1e-15)
    assert joint.velocity == pytest.approx(math.radians(72), abs=1e-15)


def test_physics_round_trip_is_exact(nominal_model):
    from powerball_pin.model.robot_model import Inertial

    rng = np.random.default_rng(3)
    model = (
        perturbed_model(nominal_model, rng)
        .with_betas(rng.uniform(-0.01, 0.01, 6))
        .with_compliances(rng.uniform(0, 3e-4, 6))
        .with_inertials(
            tuple(
                Inertial(float(m), tuple(c))
                for m, c in zip(rng.uniform(0.1, 4, 6), rng.uniform(-0.2, 0.2, (6, 3)), strict=True)
            )
        )
        .with_payload(Inertial(1.0 / 3.0, (0.0, 1e-3 / 7, 0.1)))
    )
    again = model_from_yaml(model_to_yaml(model))
    assert again.joints == model.joints  # every field, bit for bit
    assert again.payload == model.payload
    np.testing.assert_array_equal(again.dh_table(), model.dh_table())
    plain = model_from_yaml(model_to_yaml(nominal_model.with_inertials((None,) * 6)))
    assert "beta" not in model_to_yaml(plain) and "compliance" not in model_to_yaml(plain)
    assert plain.payload is None and all(
        j.beta == 0 and j.compliance == 0 and j.inertial is None for j in plain.joints
    )


def test_physics_units_converted_at_the_edge():
    data = _valid_dict()
    data["joints"][1].update(
        beta="0.1 deg",
        compliance="1e-4 rad/Nm",
        inertial={"mass": "3900 g", "com": ["12 mm", 0, 0]},
    )
    data["joints"][2].update(compliance="50 urad/Nm")
    data["payload"] = {"mass": "1.5 kg", "com": [0, 0, "40 mm"]}
    model = model_from_dict(data)
    joint = model.joints[1]
    assert joint.beta == pytest.approx(math.radians(0.1), abs=1e-18)
    assert joint.compliance == pytest.approx(1e-4, abs=1e-20)
    assert model.joints[2].compliance == pytest.approx(5e-5, abs=1e-20)
    assert joint.inertial.mass == pytest.approx(3.9, abs=1e-15)
    np.testing.assert_allclose(joint.inertial.com, (0.012, 0, 0), atol=1e-17)
    assert model.payload.mass == 1.5 and model.payload.com == pytest.approx((0, 0, 0.04), abs=1e-17)


def test_embedded_powerball_carries_estimated_inertials(nominal_model):
    assert nominal_model.has_inertials and nominal_model.payload is None
    masses = [joint.inertial.mass for joint in nominal_model.joints]
    assert all(m > 0 for m in masses) and 5.0 < sum(masses) < 20.0
    assert not np.any(nominal_model.compliances()) and not np.any(nominal_model.betas())
    assert "ESTIMATES" in (DATA_DIR / "powerball_lwa4p.yaml").read_text()


def _valid_dict():
    return yaml.safe_load((DATA_DIR / "powerball_lwa4p.yaml").read_text())


def _mutate(change):
    data = _valid_dict()
    change(data)
    return data


MALFORMED = {
    "missing joint": (lambda d: d["joints"].pop(), "joints: expected 6 joints, got 5"),
    "wrong count": (
        lambda d: d["joints"].append(dict(d["joints"][0], name="joint_7")),
        "expected 6 joints, got 7",
    ),
    "missing key": (lambda d: d["joints"][2].pop("alpha"), "joints[2].alpha: missing"),
    "non-numeric": (
        lambda d: d["joints"][1].update(a="long"),
        "joints[1].a: expected a number, got 'long'",
    ),
    "boolean": (lambda d: d["joints"][1].update(d=True), "joints[1].d: expected a number"),
    "lower above upper": (
        lambda d: d["joints"][3]["limits"].update(lower=1.0, upper=0.5),
        "joints[3].limits: lower (1.0 rad) > upper",
    ),
    "unknown key": (lambda d: d["joints"][0].update(gamma=0.1), "joints[0].gamma: unknown key"),
    "unknown top key": (lambda d: d.update(tool=1), "tool: unknown key"),
    "wrong unit": (lambda d: d["joints"][0].update(d="205 deg"), "unit 'deg' is not a length unit"),
    "missing limits": (lambda d: d["joints"][4].pop("limits"), "joints[4].limits: missing"),
    "nan": (lambda d: d["joints"][4].update(d=float("nan")), "joints[4].d: value must be finite"),
    "zero velocity": (
        lambda d: d["joints"][5]["limits"].update(velocity=0),
        "velocity: must be positive",
    ),
    "bad frame parent": (
        lambda d: d.update(frames={"tool": {"parent": "elbow", "xyz": [0, 0, 0.1]}}),
        "frames.tool.parent: unknown parent",
    ),
    "bad rotation": (
        lambda d: d.update(
            base={"matrix": [[1, 1, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}
        ),
        "base.matrix: not a rigid",
    ),
    "short xyz": (
        lambda d: d.update(frames={"tool": {"xyz": [0, 0]}}),
        "frames.tool.xyz: expected a list of 3",
    ),
    "no name": (lambda d: d.pop("name"), "name: missing"),
    "millimetres as metres": (
        lambda d: d["joints"][0].update(d=205),
        "joints[0].d: 205 is 205.0 in SI units, beyond 20",
    ),
    "degrees as radians": (
        lambda d: d["joints"][0].update(alpha=-90),
        "joints[0].alpha: -90 is -90.0 in SI units",
    ),
    "degree limits": (
        lambda d: d["joints"][2]["limits"].update(lower=-155, upper=155),
        "joints[2].limits.lower: -155 is -155.0",
    ),
    "deg/s as rad/s": (
        lambda d: d["joints"][1]["limits"].update(velocity=72),
        "this looks like deg/s",
    ),
    "division by zero": (lambda d: d["joints"][1].update(alpha="2*pi/0"), "division by zero"),
    "mass unit": (
        lambda d: d["joints"][1]["inertial"].update(mass="3.9 mm"),
        "joints[1].inertial.mass: unit 'mm' is not a mass",
    ),
    "grams as kg": (
        lambda d: d["joints"][1]["inertial"].update(mass=3900),
        "this looks like grams",
    ),
    "negative mass": (
        lambda d: d["joints"][1]["inertial"].update(mass=-1),
        "joints[1].inertial.mass: must not be negative",
    ),
    "short com": (
        lambda d: d["joints"][3]["inertial"].update(com=[0, 1]),
        "joints[3].inertial.com: expected a list of 3",
    ),
    "inertial not a mapping": (
        lambda d: d["joints"][0].update(inertial=3.9),
        "joints[0].inertial: expected a mapping",
    ),
    "inertial without mass": (
        lambda d: d["joints"][0]["inertial"].pop("mass"),
        "joints[0].inertial.mass: missing",
    ),
    "inertial unknown key": (
        lambda d: d["joints"][0]["inertial"].update(inertia=[1, 1, 1]),
        "joints[0].inertial.inertia: unknown key",
    ),
    "stiffness as compliance": (
        lambda d: d["joints"][1].update(compliance=2e4),
        "looks like a stiffness in Nm/rad",
    ),
    "compliance unit": (
        lambda d: d["joints"][1].update(compliance="1e-4 Nm/rad"),
        "unit 'Nm/rad' is not a compliance",
    ),
    "beta in mm": (
        lambda d: d["joints"][1].update(beta="1 mm"),
        "joints[1].beta: unit 'mm' is not an angle unit",
    ),
    "payload com": (
        lambda d: d.update(payload={"mass": 1.0, "com": "far"}),
        "payload.com: expected a list of 3",
    ),
    "payload mass": (
        lambda d: d.update(payload={"mass": "heavy"}),
        "payload.mass: expected a number, got 'heavy'",
    ),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_file_names_file_key_and_problem(tmp_path, case):
    change, message = MALFORMED[case]
    path = tmp_path / "broken.yaml"
    path.write_text(yaml.safe_dump(_mutate(change)))
    with pytest.raises(ModelFileError) as error:
        load_model(path)
    assert str(path) in str(error.value)
    assert message in str(error.value)


def test_unreadable_and_empty_and_invalid_yaml(tmp_path):
    with pytest.raises(ModelFileError, match="cannot be read"):
        load_model(tmp_path / "absent.yaml")
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    with pytest.raises(ModelFileError, match="is empty"):
        load_model(empty)
    invalid = tmp_path / "invalid.yaml"
    invalid.write_text("name: [unclosed\n")
    with pytest.raises(ModelFileError, match="not valid YAML"):
        load_model(invalid)


def test_frames_and_base(tmp_path):
    data = _valid_dict()
    data["base"] = {"xyz": [0.1, 0.2, 0.3], "rpy": [0, 0, "pi/2"]}
    data["frames"] = {
        "tool": {"xyz": [0, 0, "100 mm"]},
        "marker_1": {"parent": "tool", "xyz": [0.05, 0, 0], "quaternion": [0, 0, 0, 1]},
    }
    model = model_from_dict(data)
    np.testing.assert_allclose(model.transform_base_to_world[:3, 3], [0.1, 0.2, 0.3])
    np.testing.assert_allclose(model.transform_base_to_world[:3, 0], [0, 1, 0], atol=1e-15)
    marker = model.transform_frame_to_flange("marker_1")
    np.testing.assert_allclose(marker[:3, 3], [0.05, 0, 0.1], atol=1e-15)
    np.testing.assert_allclose(np.diag(marker[:3, :3]), [-1, -1, 1], atol=1e-15)
    assert model.frame_names == ["dh_flange", "tool", "marker_1"]


def test_a_negative_compliance_is_refused_and_a_calibration_writes_zero():
    """Issue 25 item 11: the model file refuses a negative compliance; a calibration whose
    estimate came out below zero (noise around a stiff joint) writes 0, so its model loads."""
    from powerball_pin.calibration.calibrated_model import calibrated_model
    from powerball_pin.calibration.parameters import CalibrationState
    from powerball_pin.model.model_file import default_model

    text = model_to_yaml(default_model().with_compliances([0, 1e-4, 1e-4, 0, 0, 0]))
    bad = text.replace("compliance: 0.0001", "compliance: -1.0e-05", 1)
    assert bad != text
    with pytest.raises(ModelFileError, match=r"joints\[1\]\.compliance: must not be negative"):
        model_from_yaml(bad)
    nominal = default_model()
    state = CalibrationState(nominal.dh_table(), np.eye(4), np.zeros((1, 3)),
                             compliance=[0.0, 1e-4, -2e-6, 0.0, 0.0, 0.0])
    model = calibrated_model(nominal, state, ("marker_1",))
    assert model.compliances().tolist() == [0.0, 1e-4, 0.0, 0.0, 0.0, 0.0]
    reread = model_from_yaml(model_to_yaml(model))
    assert reread.compliances().tolist() == model.compliances().tolist()
