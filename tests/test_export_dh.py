"""DH table CSV/JSON: exact round trip to the model, units at the edge, clear errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import perturbed_model

from powerball_pin.export import (
    DHTableError,
    dh_csv_text,
    dh_json_text,
    model_from_dh_csv,
    model_from_dh_json,
    read_dh_csv,
    write_dh_csv,
)
from powerball_pin.model.model_file import model_to_yaml


def _assert_same_model(a, b):
    assert a.name == b.name
    assert a.joints == b.joints  # dataclass equality: every float bit-identical
    np.testing.assert_array_equal(a.transform_base_to_world, b.transform_base_to_world)
    assert [(f.name, f.parent) for f in a.frames] == [(f.name, f.parent) for f in b.frames]
    for fa, fb in zip(a.frames, b.frames, strict=True):
        np.testing.assert_array_equal(fa.transform_frame_to_parent, fb.transform_frame_to_parent)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_csv_reimports_to_the_same_model(nominal_model, tmp_path, seed):
    model = perturbed_model(nominal_model, np.random.default_rng(seed))
    path = write_dh_csv(model, tmp_path / "dh.csv")
    again = model_from_dh_csv(path)
    _assert_same_model(model, again)
    assert model_to_yaml(again) == model_to_yaml(model)


def test_json_reimports_to_the_same_model(nominal_model):
    model = perturbed_model(nominal_model, np.random.default_rng(5))
    _assert_same_model(model, model_from_dh_json(text=dh_json_text(model)))


def test_csv_header_names_units_and_rows(nominal_model):
    text = dh_csv_text(nominal_model)
    header = next(line for line in text.splitlines() if not line.startswith("#"))
    # the embedded Powerball carries (estimated) link inertials and efforts, so the inertial
    # columns follow the limits and the effort (N m) comes last
    assert header == (
        "joint,theta_offset_rad,d_m,a_m,alpha_rad,lower_rad,upper_rad,velocity_rad_per_s,"
        "mass_kg,com_x_m,com_y_m,com_z_m,effort_Nm"
    )
    geometric = dh_csv_text(nominal_model.with_inertials((None,) * 6))
    assert next(line for line in geometric.splitlines() if not line.startswith("#")) == (
        "joint,theta_offset_rad,d_m,a_m,alpha_rad,lower_rad,upper_rad,velocity_rad_per_s,effort_Nm")
    rows = [line.split(",") for line in text.splitlines()[1:] if not line.startswith("#")][1:]
    assert [r[0] for r in rows] == nominal_model.joint_names
    np.testing.assert_array_equal(np.array([r[1:5] for r in rows], float), nominal_model.dh_table())


def test_hand_written_csv_in_degrees_and_millimetres(nominal_model):
    lines = ["joint,theta_offset_deg,d_mm,a_mm,alpha_deg,lower_deg,upper_deg,velocity_deg_per_s"]
    degrees = [170, 110, 155, 170, 140, 170]
    for joint, limit in zip(nominal_model.joints, degrees, strict=True):
        lines.append(
            f"{joint.name},{math.degrees(joint.theta_offset)},{joint.d * 1000},{joint.a * 1000},"
            f"{math.degrees(joint.alpha)},{-limit},{limit},72"
        )
    model = model_from_dh_csv(text="\n".join(lines) + "\n")
    np.testing.assert_allclose(model.dh_table(), nominal_model.dh_table(), atol=1e-12)
    for a, b in zip(model.joint_limits(), nominal_model.joint_limits(), strict=True):
        np.testing.assert_allclose(a, b, atol=1e-12)
    np.testing.assert_allclose(model.velocity_limits(), nominal_model.velocity_limits(), atol=1e-12)


def test_beta_column_is_read_into_the_model(nominal_model):
    text = dh_csv_text(nominal_model)
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("joint,"))
    with_beta = [*lines[:start], lines[start].replace("alpha_rad,", "alpha_rad,beta_rad,")]
    for line in lines[start + 1:]:
        cells = line.split(",")
        with_beta.append(",".join([*cells[:5], "0.0", *cells[5:]]))
    table = read_dh_csv(text="\n".join(with_beta) + "\n")
    assert table.beta is not None and np.all(table.beta == 0.0)
    _assert_same_model(model_from_dh_csv(text="\n".join(with_beta) + "\n"), nominal_model)
    cells = with_beta[start + 3].split(",")
    cells[5] = "0.001"
    with_beta[start + 3] = ",".join(cells)
    model = model_from_dh_csv(text="\n".join(with_beta) + "\n")
    np.testing.assert_array_equal(model.betas(), [0, 0, 0.001, 0, 0, 0])


@pytest.mark.parametrize("seed", [0, 1])
def test_physics_round_trips_through_csv_and_json(nominal_model, seed):
    from powerball_pin.model.robot_model import Inertial

    rng = np.random.default_rng(seed)
    model = (
        perturbed_model(nominal_model, rng)
        .with_betas([0, rng.uniform(-0.01, 0.01), 0, 0, 0, 0])
        .with_compliances(rng.uniform(0, 2e-4, 6))
        .with_payload(Inertial(1.0 / 3.0, (0.0, 0.01, 0.1 / 7)))
    )
    for text, reader in (
        (dh_csv_text(model), model_from_dh_csv),
        (dh_json_text(model), model_from_dh_json),
    ):
        again = reader(text=text)
        _assert_same_model(model, again)
        assert again.payload == model.payload
        assert model_to_yaml(again) == model_to_yaml(model)
    # a table without physics takes it from the template
    geometric = model.with_inertials((None,) * 6).with_compliances(np.zeros(6)).with_payload(None)
    again = model_from_dh_csv(text=dh_csv_text(geometric), template=model)
    assert again.joints == model.joints and again.payload == model.payload


def test_missing_limits_need_a_template(nominal_model):
    lines = ["joint,theta_offset_rad,d_m,a_m,alpha_rad"]
    lines += [
        f"{j.name},{j.theta_offset!r},{j.d!r},{j.a!r},{j.alpha!r}" for j in nominal_model.joints
    ]
    text = "\n".join(lines) + "\n"
    with pytest.raises(DHTableError, match="no joint limits"):
        model_from_dh_csv(text=text)
    model = model_from_dh_csv(text=text, template=nominal_model)
    assert model.joints == nominal_model.joints


@pytest.mark.parametrize(
    ("header", "row", "message"),
    [
        (
            "joint,theta_offset,d_m,a_m,alpha_rad",
            "j1,0,0,0,0",
            "column 'theta_offset': has no unit",
        ),
        (
            "joint,theta_offset_rad,d_in,a_m,alpha_rad",
            "j1,0,0,0,0",
            "column 'd_in': unknown unit 'in'",
        ),
        ("joint,theta_offset_rad,d_m,a_m", "j1,0,0,0", "missing alpha"),
        (
            "joint,theta_offset_rad,d_m,a_m,alpha_rad",
            "j1,0,abc,0,0",
            "line 2, column d_m: expected a number",
        ),
        (
            "joint,theta_offset_rad,d_m,a_m,alpha_rad",
            "j1,0,nan,0,0",
            "line 2, column d_m: value must be finite",
        ),
        (
            "joint,theta_offset_rad,d_m,a_m,alpha_rad",
            "j1,0,0,0",
            "line 2: expected 5 columns, got 4",
        ),
        (
            "joint,theta_offset_rad,d_m,a_m,alpha_rad,lower_rad",
            "j1,0,0,0,0,0",
            "limits need lower, upper",
        ),
        (
            "joint,theta_offset_rad,d_m,a_m,alpha_rad,harmonic_sin_rad",
            "j1,0,0,0,0,0",
            "harmonics need harmonic_sin and harmonic_cos; missing harmonic_cos",
        ),
        (
            "joint,theta_offset_rad,d_m,a_m,alpha_rad,mass_kg,com_x_m",
            "j1,0,0,0,0,1,0",
            "inertials need mass, com_x, com_y and com_z; missing com_y, com_z",
        ),
        ("name,theta_offset_rad", "j1,0", "must start with the column 'joint'"),
    ],
)
def test_bad_csv_names_the_problem(header, row, message):
    with pytest.raises(DHTableError, match=message):
        model_from_dh_csv(text=f"{header}\n{row}\n")


def test_unreadable_file_is_a_clear_error(tmp_path):
    with pytest.raises(DHTableError, match=r"missing\.csv: file: cannot be read"):
        read_dh_csv(tmp_path / "missing.csv")


def test_path_and_text_are_explicit(tmp_path, nominal_model):
    path = (
        tmp_path / "one line.csv"
    )  # a file name without a newline, text without one: no guessing either way
    path.write_text(dh_csv_text(nominal_model))
    _assert_same_model(model_from_dh_csv(str(path)), model_from_dh_csv(text=path.read_text()))
    with pytest.raises(TypeError, match=r"exactly one of path= .* or text="):
        read_dh_csv(path, text=path.read_text())
    with pytest.raises(TypeError, match="exactly one of path="):
        model_from_dh_json()
