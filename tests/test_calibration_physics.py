"""Calibration of joint compliance under gravity and Hayati beta, and the model selection behind
them.

Truth is built from the model layer alone (perturbed DH values, ``with_betas``,
``with_compliances``, deflection ``q - C g(q)`` from ``model.gravity`` and the
NumPy DH forward kinematics); the calibration only sees the commanded angles
and noisy marker positions.
"""

import json
import math

import numpy as np
import pytest

from powerball_pin.calibration.measurement_model import MarkerMeasurementModel, gravity_torques_for
from powerball_pin.calibration.observations import MarkerObservations
from powerball_pin.calibration.parameters import CalibrationState, ParameterSpace
from powerball_pin.calibration.pipeline import CalibrationOptions, calibrate
from powerball_pin.calibration.report import write_outputs
from powerball_pin.calibration.synthetic import (
    ANGLE_STD,
    DEFAULT_CAMERA_POSE,
    DEFAULT_MARKER_OFFSETS,
    LENGTH_STD,
    SyntheticTruth,
    marker_positions,
)
from powerball_pin.cli import main
from powerball_pin.model.dh_jacobian import marker_position_jacobian
from powerball_pin.model.dh_kinematics import positions_dh
from powerball_pin.model.gravity import deflected_configuration
from powerball_pin.model.kinematics import Kinematics
from powerball_pin.model.model_file import default_model, load_model
from powerball_pin.model.perturbation import perturbed_model

NOISE = 1e-4
# DH entries a position-only tracker cannot separate from the camera, the markers or each other stay
# at nominal
MASK = np.ones((6, 4), dtype=bool)
for _i, _c in [(0, 0), (0, 1), (2, 1), (5, 0), (5, 1), (5, 2), (5, 3)]:
    MASK[_i, _c] = False
COMPLIANCE = np.array([0.0, 1.0e-4, 1.5e-4, 0.0, 0.0, 0.0])
"""rad/Nm: stiffness 10,000 and 6,700 Nm/rad on the shoulder and elbow, harmonic-drive modules of
this size."""
BETA_2 = 1.5e-3  # rad: axis 3 tilted by 0.09 deg about the y axis of frame 2


def _case(seed, count, compliance=None, beta_2=0.0, markers=3):
    rng = np.random.default_rng(seed)
    nominal = default_model()
    true = perturbed_model(nominal, rng, LENGTH_STD, ANGLE_STD, distribution="gaussian", mask=MASK)
    if compliance is not None:
        true = true.with_compliances(compliance)
    true = true.with_betas([0.0, beta_2, 0.0, 0.0, 0.0, 0.0])
    truth = SyntheticTruth(true, DEFAULT_CAMERA_POSE, DEFAULT_MARKER_OFFSETS[:markers], NOISE)
    q = nominal.random_configurations(count, rng)
    positions = marker_positions(truth, deflected_configuration(true, q), rng)
    observations = MarkerObservations(
        q, positions, tuple(f"marker_{k + 1}" for k in range(markers))
    )
    return nominal, truth, observations


def test_dh_jacobian_with_beta_matches_numpy_fk_pinocchio_and_finite_differences():
    rng = np.random.default_rng(2)
    model = perturbed_model(default_model(), rng, LENGTH_STD, ANGLE_STD, distribution="gaussian")
    model = model.with_betas([0.0, 0.004, 0.0, -0.002, 0.0, 0.0])
    q = model.random_configurations(4, rng)
    offset = np.array([0.03, -0.02, 0.08])
    positions, jacobian = marker_position_jacobian(
        q, model.dh_table(), model.transform_base_to_world, offset, model.betas()
    )
    np.testing.assert_allclose(positions[:, 0], positions_dh(model, q, offset), atol=1e-12)
    kinematics = Kinematics(model)
    for n in range(len(q)):
        pose = kinematics.transform_frame_to_world(q[n], "dh_flange")
        np.testing.assert_allclose(positions[n, 0], pose[:3, :3] @ offset + pose[:3, 3], atol=1e-12)
    step = 1e-6
    for i in range(6):
        for c in range(5):
            table, beta = model.dh_table(), model.betas()
            plus, minus = (table.copy(), beta.copy()), (table.copy(), beta.copy())
            if c < 4:
                plus[0][i, c] += step
                minus[0][i, c] -= step
            else:
                plus[1][i] += step
                minus[1][i] -= step
            numeric = (positions_dh(model.with_betas(plus[1]), q, offset, plus[0])
                       - positions_dh(model.with_betas(minus[1]), q, offset, minus[0])) / (2 * step)
            np.testing.assert_allclose(jacobian[:, 0, :, i, c], numeric, atol=1e-8)


def test_beta_compliance_and_delay_columns_match_central_differences_and_normal_equations():
    nominal, _, observations = _case(1, 9, markers=2)
    dq = np.random.default_rng(0).normal(size=observations.q.shape)
    observations = observations.with_velocities(dq)
    state = CalibrationState(
        nominal.dh_table(),
        DEFAULT_CAMERA_POSE,
        DEFAULT_MARKER_OFFSETS[:2],
        delay_s=0.003,
        beta=[0.0, 0.01, 0.0, 0.0, 0.0, 0.0],
        compliance=COMPLIANCE * 3,
    )
    space = ParameterSpace(state, observations.marker_names, delay=True, beta=True, compliance=True)
    torques = gravity_torques_for(nominal, observations.q)
    assert np.ptp(torques[:, 1]) > 5.0  # Nm: the shoulder's load varies
    measurement = MarkerMeasurementModel(
        nominal, observations, space, torques, chunk_size=4
    )  # several chunks
    vector = space.pack(state)
    vector[24:27] = [0.1, -0.2, 0.05]
    analytic = measurement.jacobian(vector)
    numeric = np.empty_like(analytic)
    for j in range(space.size):
        step = 1e-7 if space.kind(j) == "compliance" else 1e-6  # 1e-7 rad/Nm x ~30 Nm ~ 3 urad
        e = np.zeros(space.size)
        e[j] = step
        numeric[:, j] = (measurement.residuals(vector + e) - measurement.residuals(vector - e)) / (
            2 * step
        )
    np.testing.assert_allclose(analytic, numeric, rtol=1e-6, atol=1e-8)
    r = measurement.residuals(vector)
    w = np.random.default_rng(1).uniform(0.2, 1.0, r.size)
    A, g = measurement.normal_equations(vector, r, w, free_only=False)
    np.testing.assert_allclose(A, analytic.T @ (analytic * w[:, None]), rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(g, analytic.T @ (w * r), rtol=1e-10, atol=1e-14)


def test_compliant_arm_with_beta_recovered_within_three_sigma_at_the_noise_floor():
    nominal, truth, observations = _case(7, 500, COMPLIANCE, BETA_2)
    result = calibrate(observations, nominal, CalibrationOptions(loss="linear"))
    assert sorted(result.model_selection.chosen) == ["beta", "compliance"]
    assert any("beta_2 (Hayati" in note for note in result.notes)
    true_vector = result.space.pack(
        CalibrationState(
            truth.model.dh_table(),
            DEFAULT_CAMERA_POSE,
            DEFAULT_MARKER_OFFSETS,
            beta=truth.model.betas(),
            compliance=truth.model.compliances(),
        )
    )
    free = result.space.free.copy()
    free[24:30] = (
        False  # the camera rotation vector is relative to the start reference; compared below
    )
    error = (result.vector - true_vector)[free]
    assert np.all(np.abs(error) < 3 * result.std[free]), dict(
        zip(np.array(result.space.names)[free], np.round(error / result.std[free], 2), strict=True)
    )
    np.testing.assert_allclose(result.transform_world_to_camera, DEFAULT_CAMERA_POSE, atol=1e-3)
    for j in (1, 2):  # shoulder and elbow: informative, not trivially within 3 sigma
        assert result.compliance_std[j] < 0.05 * COMPLIANCE[j]
    assert result.beta_std[1] < 0.1 * BETA_2
    floor = NOISE * math.sqrt(3)
    assert result.holdout_after.rms < 1.1 * floor
    assert result.holdout_geometric.rms > 2.0 * floor  # the geometric model is measurably worse
    np.testing.assert_allclose(result.model.compliances(), result.compliance)
    np.testing.assert_allclose(result.model.betas(), result.beta)


def test_model_selection_adds_compliance_only_on_evidence():
    without = with_compliance = 0
    for seed in range(20):
        options = CalibrationOptions(loss="linear", beta="none", holdout_fraction=0.0)
        nominal, _, observations = _case(100 + seed, 80, markers=2)
        without += "compliance" in calibrate(observations, nominal, options).model_selection.chosen
        nominal, _, observations = _case(100 + seed, 80, COMPLIANCE, markers=2)
        with_compliance += (
            "compliance" in calibrate(observations, nominal, options).model_selection.chosen
        )
    assert without <= 1
    assert with_compliance == 20


def test_calibrated_model_carries_frames_and_marker_frames(tmp_path, capsys):
    nominal, _, observations = _case(3, 120, markers=2)
    result = calibrate(observations, nominal, CalibrationOptions(compliance="none", beta="none"))
    paths = write_outputs(result, tmp_path, plots=False)
    model = load_model(paths["model"])
    assert [frame.name for frame in model.frames] == [f.name for f in nominal.frames] + [
        "marker_1",
        "marker_2",
    ]
    report = json.loads(paths["report"].read_text())
    assert (
        report["model_selection"]["mode"] == "explicit"
        and report["held_out"]["geometric"] is not None
    )
    assert len(report["deflection"]["joints"]) == 6
    q = observations.q[5]
    capsys.readouterr()
    assert (
        main(["fk", *map(str, q), "--model", str(paths["model"]), "--frame", "marker_2", "--json"])
        == 0
    )
    pose = np.array(json.loads(capsys.readouterr().out)["transform_frame_to_world"])
    measurement = MarkerMeasurementModel(nominal, observations.subset([5]), result.space)
    np.testing.assert_allclose(pose[:3, 3], measurement.predict_world(result.state)[1], atol=1e-9)


def test_options_and_cli_reject_bad_terms(capsys):
    with pytest.raises(ValueError, match="compliance joints"):
        CalibrationOptions(compliance=(0, 2))
    with pytest.raises(ValueError, match="beta must be"):
        CalibrationOptions(beta="maybe")
    with pytest.raises(SystemExit) as raised:
        main(["calibrate", "x", "-o", "y", "--compliance", "2,9"])
    assert raised.value.code == 2 and "joint numbers must be 1..6" in capsys.readouterr().err


def test_cli_on_the_simulators_realistic_compliant_arm(tmp_path, capsys):
    """The measurement simulator as it is (realistic Powerball stiffness, 0.1 deg beta_2), through
    the CLI."""
    from powerball_pin.measurement.simulator import (
        REALISTIC_POWERBALL_COMPLIANCE,
        SimulationSettings,
        simulate_dataset,
    )

    settings = SimulationSettings(seed=3, sequence="static-poses", pose_count=60,
                                  compliance_rad_per_nm=REALISTIC_POWERBALL_COMPLIANCE,
                                  beta_rad=(0.0, math.radians(0.1), 0.0, 0.0, 0.0, 0.0))
    simulation = simulate_dataset(settings)
    simulation.write(tmp_path / "data")
    assert (
        main(
            [
                "calibrate",
                str(tmp_path / "data"),
                "-o",
                str(tmp_path / "out"),
                "--quiet",
                "--no-plots",
            ]
        )
        == 0
    )
    capsys.readouterr()
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert sorted(report["model_selection"]["chosen_terms"]) == ["beta", "compliance"]
    held = report["held_out"]
    assert (
        held["after"]["rms_m"]
        < 1.1 * settings.noise_m * math.sqrt(3)
        < 2 * held["geometric"]["rms_m"]
    )
    true_compliance, true_beta = simulation.true_model.compliances(), simulation.true_model.betas()
    for joint in report["deflection"]["joints"]:
        j = joint["joint"] - 1
        if joint["compliance_estimated"]:
            assert (
                abs(joint["compliance_rad_per_Nm"] - true_compliance[j])
                < 3 * joint["compliance_std_rad_per_Nm"]
            )
        if joint["beta_estimated"]:
            assert abs(joint["beta_rad"] - true_beta[j]) < 3 * joint["beta_std_rad"]
    assert (
        report["deflection"]["joints"][1]["compliance_estimated"]
        and report["deflection"]["joints"][2]["compliance_estimated"]
        and report["deflection"]["joints"][1]["beta_estimated"]
    )


def test_selection_test_is_the_wilcoxon_signed_rank_test_of_scipy():
    from scipy.stats import wilcoxon

    from powerball_pin.calibration.model_selection import paired_one_sided_p_value

    rng = np.random.default_rng(4)
    for n in (6, 16, 17, 60):
        d = rng.standard_t(3, size=n) + 0.4
        method = "exact" if n <= 16 else "approx"
        expected = wilcoxon(d, alternative="greater", method=method, correction=n > 16).pvalue
        assert paired_one_sided_p_value(d) == pytest.approx(expected, rel=1e-9)
    assert paired_one_sided_p_value(np.zeros(10)) == 1.0


def test_without_inertial_data_the_compliances_are_effective_values_on_lumped_masses():
    from powerball_pin.model.gravity import with_lumped_mass_inertials

    rng = np.random.default_rng(9)
    nominal = default_model().with_inertials((None,) * 6)
    assert not nominal.has_inertials
    # the true arm's masses are the lumped estimate from the nominal lengths: the torque shape the
    # estimate assumes
    true = perturbed_model(
        with_lumped_mass_inertials(nominal),
        rng,
        LENGTH_STD,
        ANGLE_STD,
        distribution="gaussian",
        mask=MASK,
    ).with_compliances(COMPLIANCE)
    truth = SyntheticTruth(true, DEFAULT_CAMERA_POSE, DEFAULT_MARKER_OFFSETS[:2], NOISE)
    q = nominal.random_configurations(200, rng)
    observations = MarkerObservations(
        q, marker_positions(truth, deflected_configuration(true, q), rng), ("marker_1", "marker_2")
    )
    result = calibrate(observations, nominal, CalibrationOptions(loss="linear", beta="none"))
    assert result.effective_compliance and any("effective values" in note for note in result.notes)
    assert "compliance" in result.model_selection.chosen
    for j in (1, 2):
        assert abs(result.compliance[j] - COMPLIANCE[j]) < 3 * result.compliance_std[j]
    assert result.model.has_inertials  # the lumped masses the compliances refer to travel with them
    carried = [joint.inertial for joint in result.model.joints]
    assert carried == list(with_lumped_mass_inertials(nominal).joints[j].inertial for j in range(6))


def test_selection_prunes_a_compliance_the_data_do_not_need():
    only_shoulder = np.array([0.0, 1.0e-4, 0.0, 0.0, 0.0, 0.0])
    nominal, _, observations = _case(12, 300, only_shoulder, markers=2)
    result = calibrate(observations, nominal, CalibrationOptions(loss="linear", beta="none"))
    assert result.model_selection.chosen == ["compliance"]
    assert "dropped by the model selection" in result.identifiability.fixed_reasons["compliance_3"]
    assert abs(result.compliance[1] - 1.0e-4) < 3 * result.compliance_std[1]
    assert np.isnan(result.compliance_std[2]) and result.compliance[2] == 0.0
