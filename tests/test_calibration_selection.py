"""The model selection on small static campaigns (issue 23): poses as groups, repeated readings,
a test that can reach its significance, data sufficiency by equations, gravity at the estimate.

Truth: the project's simulator (``simulate_dataset``, static poses, realistic Powerball
compliance) makes the hidden arm, the tracker pose, the markers and the poses; repeated readings
of a pose are drawn here from that truth (``synthetic.marker_positions`` of the deflected
configuration plus fresh tracker noise; joint readings with the simulator's encoder noise), so
the calibration sees what a laser tracker writes. Decisions are compared with the truth (is the
compliance there or not), never with numbers the code printed once.
"""

import math

import numpy as np
import pytest

from powerball_pin.calibration.cross_validation import CrossValidation
from powerball_pin.calibration.from_logs import calibrate_logs
from powerball_pin.calibration.measurement_model import MarkerMeasurementModel
from powerball_pin.calibration.model_selection import (
    groups_needed,
    paired_one_sided_p_value,
    smallest_reachable_p,
)
from powerball_pin.calibration.observations import MarkerObservations
from powerball_pin.calibration.pipeline import CalibrationOptions, calibrate, prepare, start
from powerball_pin.calibration.pose_groups import pose_index, repeatability
from powerball_pin.calibration.preparation import check_data_sufficiency, training_group_count
from powerball_pin.calibration.report import summary_lines
from powerball_pin.calibration.robust_fit import robust_fit
from powerball_pin.calibration.synthetic import SyntheticTruth, marker_positions
from powerball_pin.errors import CalibrationError
from powerball_pin.measurement.simulator import (
    REALISTIC_POWERBALL_COMPLIANCE,
    SimulationSettings,
    simulate_dataset,
)
from powerball_pin.model.gravity import deflected_configuration

ENCODER_NOISE = 1e-5  # rad, the simulator's default
FAST = CalibrationOptions(loss="linear")  # the rate tests: least squares, both families auto


def campaign(seed, poses, noise_m, compliant=True, readings=1, markers=3):
    """(nominal, true model, observations) of a static campaign of the simulator's arm;
    ``compliant``: True (realistic compliance), False (none) or a factor on the realistic ones."""
    settings = SimulationSettings(seed=seed, sequence="static-poses", pose_count=poses,
                                  noise_m=noise_m, marker_count=markers, dropout_rate=0.0,
                                  compliance_rad_per_nm=REALISTIC_POWERBALL_COMPLIANCE)
    simulation = simulate_dataset(settings)
    true = simulation.true_model.with_compliances(
        float(compliant) * simulation.true_model.compliances())
    q = simulation.joints.q[:poses]  # one joint reading per pose (stop-and-measure)
    rng = np.random.default_rng(1000 + seed)
    truth = SyntheticTruth(true, simulation.transform_world_to_camera,
                           simulation.marker_offsets_in_flange, noise_m)
    q_read = np.repeat(q, readings, axis=0)
    if readings > 1:  # each reading of a pose: the encoders jitter, the tracker measures again
        q_read = q_read + rng.normal(0.0, ENCODER_NOISE, q_read.shape)
    positions = marker_positions(truth, deflected_configuration(true, np.repeat(q, readings,
                                                                                 axis=0)), rng)
    names = tuple(f"marker_{k + 1}" for k in range(markers))
    return simulation.nominal_model, true, MarkerObservations(q_read, positions, names)


def test_repeated_readings_are_one_pose_and_their_scatter_is_the_repeatability():
    _, _, observations = campaign(3, 20, 4e-5, readings=10)
    order = np.random.default_rng(0).permutation(observations.sample_count)
    shuffled = observations.subset(order)  # readings of one pose need not be consecutive
    pose = pose_index(shuffled.q)
    assert pose.max() + 1 == 20 and np.all(np.bincount(pose) == 10)
    assert np.all([np.unique(pose[order // 10 == p]).size == 1 for p in range(20)])
    spread = repeatability(shuffled, pose)
    # 20 poses x 3 markers x 9 degrees of freedom x 3 axes: the pooled sigma within 10 %
    assert spread.degrees_of_freedom == 540 and spread.repeated_poses == 20
    assert abs(spread.sigma_m - 4e-5) < 0.1 * 4e-5
    moved = observations.q.copy()
    moved[5] += 3e-4  # beyond the tolerance: a pose of its own
    assert pose_index(moved).max() + 1 == 21


def test_smallest_reachable_p_is_what_the_test_returns_when_every_group_gains():
    for n in range(1, 40):
        assert paired_one_sided_p_value(np.arange(1.0, n + 1)) == pytest.approx(
            smallest_reachable_p(n), rel=1e-12)
    assert groups_needed(0.01) == 7 and smallest_reachable_p(7) < 0.01 <= smallest_reachable_p(6)
    assert groups_needed(0.05) == 5


@pytest.mark.parametrize("markers", [1, 2, 3])
def test_every_data_size_the_calibration_accepts_can_reach_alpha(markers):
    """Any static campaign that passes the data-sufficiency check leaves the test enough training
    poses to reach alpha (so 'auto' can always say yes); the check itself is the one the pipeline
    runs, with the identifiable-parameter count of this arm and marker count."""
    nominal, _, observations = campaign(0, 30, 3e-5, markers=markers)
    started = start(prepare(observations, nominal, FAST), nominal, FAST, lambda _: None)
    accepted = []
    for poses in range(3, 200):
        try:
            check_data_sufficiency(poses, markers, 3 * markers * training_group_count(
                poses, FAST.holdout_fraction, FAST.holdout_blocks), started.identifiable, markers,
                FAST.holdout_fraction, FAST.holdout_blocks)
        except CalibrationError:
            assert not accepted  # monotone: more poses are never refused
            continue
        accepted.append(poses)
        training = training_group_count(poses, FAST.holdout_fraction, FAST.holdout_blocks)
        assert smallest_reachable_p(training) < FAST.selection_alpha, (poses, training)
    assert accepted and accepted[0] <= {1: 30, 2: 16, 3: 12}[markers]


def test_eighteen_poses_of_three_points_calibrate_and_eight_of_one_are_refused_with_the_need():
    nominal, _, observations = campaign(4, 18, 3e-5)
    result = calibrate(observations, nominal, FAST)
    assert "compliance" in result.model_selection.chosen
    nominal, _, few = campaign(5, 8, 3e-5, markers=1)
    with pytest.raises(CalibrationError) as refused:
        calibrate(few, nominal, FAST)
    message = str(refused.value)
    assert "\n" not in message
    equations = 3 * training_group_count(8, FAST.holdout_fraction, FAST.holdout_blocks)
    assert message.startswith(f"too little data: 8 poses x 1 point give {equations} training ")
    needed = int(message.split("measure at least ")[1].split(" poses")[0])
    nominal, _, enough = campaign(5, needed, 3e-5, markers=1)
    assert calibrate(enough, nominal, FAST).model_selection.groups >= 7  # the need is enough
    nominal, _, fewer = campaign(5, needed - 1, 3e-5, markers=1)
    with pytest.raises(CalibrationError, match="too little data"):
        calibrate(fewer, nominal, FAST)


def test_a_selection_that_cannot_reach_alpha_is_refused_with_what_to_do():
    nominal, _, observations = campaign(6, 30, 3e-5)
    strict = CalibrationOptions(loss="linear", selection_alpha=1e-9)  # needs 48 groups
    training = training_group_count(30, strict.holdout_fraction, strict.holdout_blocks)
    with pytest.raises(CalibrationError) as refused:
        calibrate(observations, nominal, strict)
    assert str(refused.value) == (
        f"model selection of beta, compliance refused: a one-sided signed-rank test over "
        f"{training} training poses cannot reach p below {smallest_reachable_p(training):.3g} "
        f"(alpha 1e-09); measure at least {groups_needed(1e-9)} training poses, or choose the "
        "terms explicitly (--compliance none|all|2,3, --beta none|on)"
    )
    explicit = CalibrationOptions(loss="linear", selection_alpha=1e-9, compliance=(2, 3),
                                  beta="none")
    result = calibrate(observations, nominal, explicit)  # explicit terms need no test
    assert result.model_selection.mode == "explicit"
    assert result.model_selection.estimated == ["compliance_2", "compliance_3"]
    line = next(x for x in summary_lines(result) if x.startswith("terms estimated"))
    assert line == ("terms estimated beyond the geometry: compliance_2, compliance_3 "
                    "(asked for: compliance)")
    held = next(x for x in summary_lines(result) if x.startswith("held-out ("))
    assert "geometric model RMS" in held and "chosen model RMS" in held


def test_one_step_leave_one_pose_out_equals_refitting_without_the_pose():
    nominal, _, observations = campaign(7, 20, 3e-5)
    prepared = prepare(observations, nominal, FAST)
    started = start(prepared, nominal, FAST, lambda _: None)
    space = started.space
    free = space.free.copy()
    fit, _ = robust_fit(MarkerMeasurementModel(nominal, observations, space, started.torques),
                        started.start_vector, FAST, None, "all")
    cross_validation = CrossValidation(nominal, space, observations, started.torques,
                                       prepared.pose, 5, "linear", None, lambda _: fit.vector)
    mse, _ = cross_validation.held_out(free)
    refit = np.empty(20)
    for p in range(20):
        inside, outside = np.flatnonzero(prepared.pose != p), np.flatnonzero(prepared.pose == p)
        solved, _ = robust_fit(MarkerMeasurementModel(nominal, observations.subset(inside), space,
                                                      started.torques[inside]),
                               fit.vector, FAST, None, "without one pose")
        test = MarkerMeasurementModel(nominal, observations.subset(outside), space,
                                      started.torques[outside])
        refit[p] = np.mean(np.sum(test.errors(solved.vector) ** 2, axis=1))
    np.testing.assert_allclose(mse, refit, rtol=0.02)


def test_the_six_simulated_runs_of_the_issue_keep_compliance_and_reach_the_noise_floor():
    """``powerball simulate --sequence static-poses --poses 30 --noise-mm 0.03 --compliance
    realistic --dropout 0 --seed N`` for N = 0..5, calibrated with the default options."""
    for seed in range(6):
        settings = SimulationSettings(seed=seed, sequence="static-poses", pose_count=30,
                                      noise_m=3e-5, dropout_rate=0.0,
                                      compliance_rad_per_nm=REALISTIC_POWERBALL_COMPLIANCE)
        simulation = simulate_dataset(settings)
        result = calibrate_logs(simulation.joints, simulation.tracker, simulation.nominal_model,
                                0.0).result
        floor = 3e-5 * math.sqrt(3)
        assert "compliance" in result.model_selection.chosen, seed
        # the noise floor of a prediction: noise plus the estimate's own spread (P / n_train)
        assert result.holdout_after.rms < 1.5 * floor < 0.2 * result.holdout_geometric.rms, seed


def _rates(poses, readings, compliant):
    kept = added = 0
    for seed in range(20):
        noise = (2e-5, 3e-5, 4e-5, 5e-5)[seed % 4]
        nominal, _, observations = campaign(100 + seed, poses, noise, compliant, readings)
        chosen = calibrate(observations, nominal, FAST).model_selection.chosen
        kept += "compliance" in chosen
        added += len(chosen)
    return kept, added


@pytest.mark.parametrize("readings", [1, 10])
@pytest.mark.parametrize("poses", [20, 30, 40])
def test_auto_keeps_compliance_when_present_and_adds_nothing_when_absent(poses, readings):
    kept, _ = _rates(poses, readings, compliant=True)
    assert kept >= 19
    _, added = _rates(poses, readings, compliant=False)
    assert added <= 1


def test_gravity_torques_at_the_estimate_remove_the_bias_of_the_nominal_torques():
    """A grossly built arm (DH errors of 1 cm / 1 deg, three times the realistic sag): torques at
    the nominal geometry bias the compliances by many sigma; recomputed at the estimate they are
    within 3 sigma of the truth and the held-out error is at the floor."""
    from test_calibration_physics import MASK

    from powerball_pin.calibration.synthetic import DEFAULT_CAMERA_POSE, DEFAULT_MARKER_OFFSETS
    from powerball_pin.model.gravity import gravity_torques
    from powerball_pin.model.model_file import default_model
    from powerball_pin.model.perturbation import perturbed_model

    rng = np.random.default_rng(1)
    nominal = default_model()
    true = perturbed_model(nominal, rng, 0.01, math.radians(1.0), distribution="gaussian",
                           mask=MASK).with_compliances([0.0, 3e-4, 4.5e-4, 0.0, 0.0, 0.0])
    q = nominal.random_configurations(300, rng)
    truth = SyntheticTruth(true, DEFAULT_CAMERA_POSE, DEFAULT_MARKER_OFFSETS, 1e-5)
    observations = MarkerObservations(q, marker_positions(truth, deflected_configuration(true, q),
                                                          rng), ("m1", "m2", "m3"))
    options = CalibrationOptions(loss="linear", beta="none", compliance=(2, 3))
    result = calibrate(observations, nominal, options)
    assert result.gravity_iterations >= 1
    # the torques of the final fit are the calibrated model's own (model layer, Pinocchio-checked)
    own = gravity_torques(result.model, q)
    assert np.abs(result.gravity_torques - own).max() < 0.01 * np.abs(own).max()
    z = (result.compliance - true.compliances())[1:3] / result.compliance_std[1:3]
    assert np.all(np.abs(z) < 3), z
    assert result.holdout_after.rms < 1.2 * 1e-5 * math.sqrt(3)
    # the same fit with the torques of the nominal model (what the pipeline did before)
    at_nominal = MarkerMeasurementModel(nominal, observations, result.space,
                                        gravity_torques(nominal, q))
    biased, _ = robust_fit(at_nominal, result.vector, options, None, "nominal torques")
    z_nominal = (biased.vector[result.space.compliance_slice] - true.compliances())[1:3]
    assert np.abs(z_nominal / result.compliance_std[1:3]).max() > 5


def test_laser_tracker_csv_with_repeated_readings_through_the_cli(tmp_path, capsys):
    """The workflow of docs/calibration.md: 20 poses x 10 readings x 3 nests as the tracker wrote
    them (degrees, millimetres, one row per reading, a reading a second, a pose every 30 s)."""
    import json

    from powerball_pin.cli import main

    _, _, observations = campaign(8, 20, 4e-5, readings=10)
    stamps = (np.arange(200) % 10 + 30 * (np.arange(200) // 10)) * 1_000_000_000
    joints, tracker = tmp_path / "joints.csv", tmp_path / "tracker.csv"
    joints.write_text("timestamp_ns,q1,q2,q3,q4,q5,q6\n" + "".join(
        f"{t}," + ",".join(f"{v:.7f}" for v in np.degrees(row)) + "\n"
        for t, row in zip(stamps, observations.q, strict=True)))
    header = ",".join(f"nest{k + 1}_{axis}" for k in range(3) for axis in "xyz")
    tracker.write_text(f"timestamp_ns,{header}\n" + "".join(
        f"{t}," + ",".join(f"{v:.5f}" for v in row.reshape(-1) * 1e3) + "\n"
        for t, row in zip(stamps, observations.positions, strict=True)))
    common = ["calibrate", "--joints", str(joints), "--tracker", str(tracker), "--angle-unit",
              "deg", "--length-unit", "mm", "--delay", "0", "--no-plots", "--quiet"]
    assert main([*common, "-o", str(tmp_path / "out"), "--pose-tolerance", "0.01"]) == 0
    printed = capsys.readouterr().out
    assert "repeatability: 0.04" in printed or "repeatability: 0.03" in printed
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["data_kind"] == "static poses"
    spread = report["repeatability"]
    assert spread["poses"] == 20 and spread["readings"] == 200
    assert abs(spread["sigma_m"] - 4e-5) < 0.1 * 4e-5
    assert spread["pose_tolerance_rad"] == pytest.approx(math.radians(0.01))
    selection = report["model_selection"]
    assert selection["group_kind"] == "poses" and selection["groups"] == 16
    assert "compliance" in selection["chosen_terms"]
    with pytest.raises(SystemExit) as refused:
        main([*common, "-o", str(tmp_path / "bad"), "--pose-tolerance", "nan"])
    assert refused.value.code == 2 and "expected a finite number" in capsys.readouterr().err
    assert main([*common, "-o", str(tmp_path / "bad"), "--pose-tolerance", "-1"]) == 2
    assert "pose_tolerance must be a non-negative angle" in capsys.readouterr().err
