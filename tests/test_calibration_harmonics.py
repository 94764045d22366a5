"""Calibration of joint-angle harmonic errors (issue 23, item 4): Jacobian columns against
finite differences, recovery on a simulated arm with a known harmonic error, the selection's rates
with ``harmonics="auto"``, and the command line.

Truth is built from the model layer alone (perturbed DH values, ``with_harmonics``, the effective
angles ``q + h(q) - C g(q)`` of ``model.gravity`` and the NumPy DH chain); the calibration sees only
the commanded angles and noisy marker positions.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_calibration_physics import COMPLIANCE, MASK

from powerball_pin.calibration.measurement_model import MarkerMeasurementModel, gravity_torques_for
from powerball_pin.calibration.observations import MarkerObservations
from powerball_pin.calibration.parameters import CalibrationState, ParameterSpace
from powerball_pin.calibration.pipeline import CalibrationOptions, calibrate
from powerball_pin.calibration.report import report_dict
from powerball_pin.calibration.synthetic import (
    ANGLE_STD,
    DEFAULT_CAMERA_POSE,
    DEFAULT_MARKER_OFFSETS,
    LENGTH_STD,
    SyntheticTruth,
    marker_positions,
)
from powerball_pin.cli import main
from powerball_pin.model.gravity import deflected_configuration
from powerball_pin.model.model_file import default_model, load_model

NOISE = 3e-5
"""Laser-tracker noise per coordinate, m (0.03 mm)."""
HARMONIC_4 = np.array([8e-4, -6e-4])
"""(s_4, c_4), rad: a 1 mrad (0.057 deg) once-per-revolution error on joint 4."""
STATIC = {"loss": "linear", "beta": "none", "compliance": "none", "estimate_delay": False}
"""Static poses of a rigid arm: only the harmonic family is a candidate."""


def _static_case(seed, poses, harmonic_4=None, compliance=None):
    rng = np.random.default_rng(seed)
    nominal = default_model()
    from powerball_pin.model.perturbation import perturbed_model

    true = perturbed_model(nominal, rng, LENGTH_STD, ANGLE_STD, distribution="gaussian", mask=MASK)
    harmonics = np.zeros((6, 2))
    if harmonic_4 is not None:
        harmonics[3] = harmonic_4
    true = true.with_harmonics(harmonics)
    if compliance is not None:
        true = true.with_compliances(compliance)
    truth = SyntheticTruth(true, DEFAULT_CAMERA_POSE, DEFAULT_MARKER_OFFSETS, NOISE)
    q = nominal.random_configurations(poses, rng)
    positions = marker_positions(truth, deflected_configuration(true, q), rng)
    names = tuple(f"marker_{k + 1}" for k in range(3))
    return nominal, truth, MarkerObservations(q, positions, names)


def test_harmonic_columns_match_central_differences_and_normal_equations():
    nominal, _, observations = _static_case(1, 9)
    observations = observations.with_velocities(
        np.random.default_rng(0).normal(size=observations.q.shape)
    )
    harmonics = np.random.default_rng(2).uniform(-2e-3, 2e-3, (6, 2))
    state = CalibrationState(
        nominal.dh_table(), DEFAULT_CAMERA_POSE, DEFAULT_MARKER_OFFSETS, delay_s=0.002,
        beta=[0.0, 0.01, 0.0, 0.0, 0.0, 0.0], compliance=COMPLIANCE * 3, harmonics=harmonics,
    )
    space = ParameterSpace(state, observations.marker_names, delay=True, beta=True,
                           compliance=True, harmonics=True)
    assert space.names[space.harmonic_slice][6:8] == ["harmonic_sin_4", "harmonic_cos_4"]
    assert {space.unit(i) for i in range(space.harmonic_slice.start, space.harmonic_slice.stop)} \
        == {"rad"}
    torques = gravity_torques_for(nominal, observations.q)
    measurement = MarkerMeasurementModel(nominal, observations, space, torques, chunk_size=4)
    vector = space.pack(state)
    np.testing.assert_array_equal(space.unpack(vector).harmonics, harmonics)
    analytic = measurement.jacobian(vector)
    numeric = np.empty_like(analytic)
    for j in range(space.size):
        step = 1e-7 if space.kind(j) == "compliance" else 1e-6
        e = np.zeros(space.size)
        e[j] = step
        numeric[:, j] = (measurement.residuals(vector + e) - measurement.residuals(vector - e)) / (
            2 * step
        )
    np.testing.assert_allclose(analytic, numeric, rtol=1e-6, atol=1e-8)
    part = analytic[:, space.harmonic_slice]
    assert np.abs(part).min(axis=0).max() > 0 and np.abs(part).max() > 0.05  # m/rad: real columns
    r = measurement.residuals(vector)
    A, g = measurement.normal_equations(vector, r, free_only=False)
    np.testing.assert_allclose(A, analytic.T @ analytic, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(g, analytic.T @ r, rtol=1e-10, atol=1e-14)


def test_a_harmonic_error_on_one_joint_is_recovered_within_its_sigma():
    """30 static poses x 3 points, 0.03 mm: the joint-4 harmonic is estimated to within 3 sigma,
    sigma a small fraction of it, and the held-out error drops to the noise floor."""
    nominal, _, observations = _static_case(11, 30, HARMONIC_4)
    result = calibrate(observations, nominal, CalibrationOptions(**STATIC, harmonics=(4,)))
    estimate, std = result.harmonics[3], result.harmonics_std[3]
    assert np.all(np.abs(estimate - HARMONIC_4) < 3 * std), (estimate, std)
    assert np.all(std < 0.1 * np.abs(HARMONIC_4))
    assert np.isnan(result.harmonics_std[[0, 1, 2, 4, 5]]).all()  # only the joint asked for
    np.testing.assert_array_equal(result.model.harmonics()[3], estimate)  # into the model
    report = report_dict(result)
    joint_4 = report["joint_harmonics"]["joints"][3]
    assert joint_4["estimated"] and joint_4["sin_rad"] == estimate[0]
    assert report["joint_harmonics"]["joints"][0]["fixed_reason"] == (
        "not among the joints given to --harmonics"
    )
    rigid = calibrate(observations, nominal, CalibrationOptions(**STATIC))
    assert rigid.space.harmonic_slice is None  # none: not in the parameter space at all
    assert result.holdout_after.rms < 0.7 * rigid.holdout_after.rms


ENCODER_JITTER = 1e-6
"""rad: the spread of repeated encoder readings of one pose."""


def repeated_readings(observations, readings: int, seed: int):
    """Each pose read ``readings`` times: the same marker positions plus fresh tracker noise
    (0.03 mm) and jittered joint angles (the encoders of a standing arm)."""
    if readings == 1:
        return observations
    rng = np.random.default_rng(5000 + seed)
    q = np.repeat(observations.q, readings, axis=0)
    q = q + rng.normal(0.0, ENCODER_JITTER, q.shape)
    positions = np.repeat(observations.positions, readings, axis=0)
    positions = positions + rng.normal(0.0, NOISE, positions.shape)
    return MarkerObservations(q, positions, observations.marker_names)


def harmonic_selection_counts(poses: int, readings: int, seeds) -> tuple[int, int]:
    """(campaigns where the present joint-4 harmonic was kept, terms added that are not there)
    over ``seeds``, each seed calibrated once with the harmonic and once without, ``auto``."""
    kept = added = 0
    options = CalibrationOptions(**STATIC, harmonics="auto", holdout_fraction=0.0)
    for seed in seeds:
        nominal, _, observations = _static_case(seed, poses, HARMONIC_4)
        chosen = calibrate(repeated_readings(observations, readings, seed), nominal,
                           options).model_selection.chosen
        kept += "harmonics_4" in chosen
        added += any(name != "harmonics_4" for name in chosen)
        nominal, _, observations = _static_case(seed, poses)
        added += bool(calibrate(repeated_readings(observations, readings, seed), nominal,
                                options).model_selection.chosen)
    return kept, added


@pytest.mark.parametrize(("poses", "readings"), [(20, 1), (20, 10), (30, 1), (30, 10), (40, 1),
                                                 (40, 10)])
def test_auto_keeps_a_present_harmonic_and_adds_none_when_absent(poses, readings):
    """20 seeds of static campaigns like the real ones (20, 30, 40 poses x 3 points, 0.03 mm, with
    and without 10 readings per pose): with ``harmonics="auto"`` the joint-4 pair is kept in at
    least 19 when the arm has it, and a harmonic term is added at most once when it has none."""
    kept, added = harmonic_selection_counts(poses, readings, range(1000, 1020))
    assert kept >= 19
    assert added <= 1


def test_cli_simulates_a_harmonic_error_and_calibrates_it(tmp_path, capsys):
    data, out = tmp_path / "sim", tmp_path / "cal"
    assert main(["simulate", "-o", str(data), "--sequence", "static-poses", "--poses", "40",
                 "--noise-mm", "0.03", "--dropout", "0", "--seed", "4",
                 "--harmonic-error", "4:0.8:-0.6"]) == 0
    truth = json.loads((data / "truth.json").read_text())
    np.testing.assert_allclose(truth["harmonics_rad"][3], HARMONIC_4, rtol=1e-12)
    assert main(["calibrate", str(data), "-o", str(out), "--delay", "0", "--harmonics", "4",
                 "--compliance", "none", "--no-plots", "--quiet"]) == 0
    summary = capsys.readouterr().out
    assert "joint 4 harmonic error" in summary
    report = json.loads((out / "report.json").read_text())
    joint_4 = report["joint_harmonics"]["joints"][3]
    estimate = np.array([joint_4["sin_rad"], joint_4["cos_rad"]])
    std = np.array([joint_4["sin_std_rad"], joint_4["cos_std_rad"]])
    assert np.all(np.abs(estimate - HARMONIC_4) < 4 * std), (estimate, std)
    model = load_model(out / "model_calibrated.yaml")
    np.testing.assert_allclose(model.harmonics()[3], estimate, rtol=1e-12)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["calibrate", "x", "--harmonics", "7"], "joint numbers must be 1..6"),
        (["simulate", "-o", "x", "--harmonic-error", "4:0.5"], "JOINT:S_MRAD:C_MRAD"),
        (["simulate", "-o", "x", "--harmonic-error", "9:0.5:0.1"], "a joint 1..6"),
        (["simulate", "-o", "x", "--harmonic-error", "4:500:0"], "below 100"),
    ],
)
def test_bad_harmonic_arguments_are_one_line(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
    with pytest.raises(ValueError, match="harmonics must be auto, none, all or joint numbers"):
        CalibrationOptions(harmonics="sometimes")


def test_harmonic_and_compliance_together_are_both_recovered():
    """q_eff = q + h(q) - C g(q) in the simulated truth and in the measurement model alike: a
    compliant shoulder and elbow and a joint-4 harmonic, estimated together, within 3 sigma."""
    nominal, truth, observations = _static_case(12, 40, HARMONIC_4, COMPLIANCE)
    assert nominal.has_inertials  # the embedded Powerball's masses give g(q)
    options = CalibrationOptions(**{**STATIC, "compliance": (2, 3)}, harmonics=(4,))
    result = calibrate(observations, nominal, options)
    estimate, std = result.harmonics[3], result.harmonics_std[3]
    assert np.all(np.abs(estimate - HARMONIC_4) < 3 * std), (estimate, std)
    for j in (1, 2):
        error = result.compliance[j] - truth.model.compliances()[j]
        assert abs(error) < 3 * result.compliance_std[j]
        assert result.compliance_std[j] < 0.1 * COMPLIANCE[j]
