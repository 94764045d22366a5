"""Exports of a model with joint-angle harmonic errors: the DH tables and the model file hold
them; URDF, MJCF, the ROS package and OPW refuse, or with ``--approximate`` drop them and state
the flange error that costs (issue 23, item 4)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from test_joint_harmonics import HARMONICS

from powerball_pin import forward_kinematics_dh
from powerball_pin.cli import main
from powerball_pin.export.dh_csv import dh_csv_text, model_from_dh_csv
from powerball_pin.export.dh_json import dh_json_text, model_from_dh_json
from powerball_pin.export.harmonic_support import (
    HarmonicsNotRepresentableError,
    harmonic_flange_error,
    without_harmonics,
)
from powerball_pin.export.opw import opw_parameters
from powerball_pin.export.urdf_export import urdf_for_export
from powerball_pin.model.gravity import deflected_configuration
from powerball_pin.model.model_file import save_model


@pytest.fixture()
def harmonic_model(nominal_model):
    return nominal_model.with_harmonics(HARMONICS)


def test_dh_tables_hold_the_harmonics(harmonic_model):
    for text, reader in ((dh_csv_text(harmonic_model), model_from_dh_csv),
                         (dh_json_text(harmonic_model), model_from_dh_json)):
        assert "harmonic_sin" in text
        read = reader(text=text)
        np.testing.assert_array_equal(read.harmonics(), HARMONICS)
        q = read.random_configurations(50, np.random.default_rng(0))
        np.testing.assert_allclose(
            deflected_configuration(read, q), deflected_configuration(harmonic_model, q), atol=0
        )
    assert "harmonic_sin_rad" not in dh_csv_text(harmonic_model.with_harmonics(np.zeros((6, 2))))


def test_urdf_and_opw_refuse_and_the_approximation_states_its_error(harmonic_model):
    with pytest.raises(HarmonicsNotRepresentableError, match=r"joint 4 up to 0\.943 mrad .*URDF"):
        urdf_for_export(harmonic_model)
    with pytest.raises(HarmonicsNotRepresentableError, match="OPW"):
        opw_parameters(harmonic_model)
    rigid, warning = without_harmonics(harmonic_model)
    assert not rigid.has_harmonics
    position, rotation = harmonic_flange_error(harmonic_model)
    assert f"{position * 1e3:.3g} mm" in warning and 2e-4 < position < 2e-3 and rotation > 5e-4
    # the stated error is what the exported URDF really misses by: Pinocchio on the export
    model = pin.buildModelFromXML(urdf_for_export(rigid))
    data = model.createData()
    frame = model.getFrameId("dh_flange")
    q = harmonic_model.random_configurations(200, np.random.default_rng(1))
    true = forward_kinematics_dh(harmonic_model, deflected_configuration(harmonic_model, q))
    misses = []
    for qk, pose in zip(q, true, strict=True):
        pin.framesForwardKinematics(model, data, qk)
        misses.append(np.linalg.norm(data.oMf[frame].translation - pose[:3, 3]))
    assert 0.5 * position < max(misses) <= position + 1e-12
    params = opw_parameters(harmonic_model, approximate=True)
    assert params.dropped[-1] == warning


def test_export_cli_refuses_then_approximates(harmonic_model, tmp_path, capsys):
    model_file = tmp_path / "harmonic.yaml"
    save_model(harmonic_model, model_file)
    out = tmp_path / "arm.urdf"
    assert main(["export", "urdf", "--model", str(model_file), "-o", str(out)]) == 2
    error = capsys.readouterr().err
    assert "harmonic errors" in error and "--approximate" in error and len(error.splitlines()) == 1
    assert not out.exists()
    assert main(["urdf", "--model", str(model_file)]) == 2
    assert "harmonic errors" in capsys.readouterr().err
    assert main(["export", "urdf", "--model", str(model_file), "--approximate", "-o",
                 str(out)]) == 0
    assert "warning: joint-angle harmonic errors dropped" in capsys.readouterr().err
    assert out.exists()
    assert main(["export", "dh", "--model", str(model_file), "-o", str(tmp_path / "t.csv")]) == 0
    np.testing.assert_array_equal(
        model_from_dh_csv(tmp_path / "t.csv").harmonics(), HARMONICS
    )
