"""Residual joint-to-tracker delay as a calibration parameter (simulated runs with a known delay
error)."""

import math

import numpy as np
import pytest

from powerball_pin.calibration.identifiability import NO_VELOCITY_REASON
from powerball_pin.calibration.measurement_model import MarkerMeasurementModel
from powerball_pin.calibration.observations import MarkerObservations, central_difference_velocities
from powerball_pin.calibration.parameters import CalibrationState, ParameterSpace
from powerball_pin.calibration.pipeline import DISABLED_DELAY_REASON, CalibrationOptions, calibrate
from powerball_pin.calibration.report import report_dict, summary_lines
from powerball_pin.measurement.simulator import SimulationSettings, simulate_dataset
from powerball_pin.measurement.synchronisation import build_samples

DELAY_ERROR = 0.004  # s, the synchronisation error the calibration must take out


@pytest.fixture(scope="module")
def run():
    settings = SimulationSettings(seed=6, perturb_unidentifiable=False)
    return settings, simulate_dataset(settings)


@pytest.mark.parametrize(
    "with_velocities", [True, False], ids=["joint-log-velocities", "central-differences"]
)
def test_recovers_a_4_ms_delay_error_and_the_noise_floor(with_velocities):
    settings = SimulationSettings(
        seed=6, perturb_unidentifiable=False, with_velocities=with_velocities
    )
    simulation = simulate_dataset(settings)
    samples = build_samples(simulation.joints, simulation.tracker, settings.delay_s + DELAY_ERROR)
    assert (samples.dq is not None) == with_velocities
    floor = settings.noise_m * math.sqrt(3)

    result = calibrate(samples, simulation.nominal_model)
    assert result.delay_estimated
    assert result.velocity_source == ("joint log" if with_velocities else "central differences")
    residual, std = result.delay_residual_s, result.delay_residual_std_s
    # joint angles were taken 4 ms too early in joint time: the true delay is 4 ms shorter
    assert abs(residual + DELAY_ERROR) < 3 * std, (residual, std)
    assert std < 1e-4  # informative: 0.1 ms, far below the 4 ms to find
    assert result.holdout_after.rms < 1.1 * floor
    report = report_dict(result, delay_s=settings.delay_s + DELAY_ERROR)["delay_refinement"]
    assert report["refined_delay_s"] == pytest.approx(settings.delay_s, abs=3 * std)
    line = next(line for line in summary_lines(result) if line.startswith("residual delay:"))
    assert float(line.split()[2]) == pytest.approx(residual * 1e3, abs=1e-3)

    without = calibrate(samples, simulation.nominal_model, CalibrationOptions(estimate_delay=False))
    assert without.delay_fixed_reason == DISABLED_DELAY_REASON
    assert without.holdout_after.rms > 2 * floor  # what the refinement removes


def test_delay_column_matches_a_shifted_interpolation(run):
    settings, simulation = run
    delay, step = (
        settings.delay_s,
        1e-6,
    )  # a whole number of nanoseconds; error ~ step^2 q''' (encoder noise)
    shifted = {
        h: build_samples(simulation.joints, simulation.tracker, delay + h)
        for h in (-step, 0.0, step, 1e-3)
    }
    common = np.intersect1d(shifted[-step].timestamps_ns, shifted[step].timestamps_ns)
    common = np.intersect1d(common, shifted[1e-3].timestamps_ns)
    # keep the instants whose +-step window stays inside one Hermite piece (q'' jumps at the joint
    # samples)
    query, step_ns, joint_ns = (
        common - round(delay * 1e9),
        round(step * 1e9),
        simulation.joints.timestamps_ns,
    )
    common = common[
        np.searchsorted(joint_ns, query - step_ns) == np.searchsorted(joint_ns, query + step_ns)
    ]
    assert common.size > 5000

    def observations(samples):
        keep = np.isin(samples.timestamps_ns, common)
        return MarkerObservations(
            samples.q[keep],
            samples.positions[keep],
            tuple(samples.marker_names),
            samples.timestamps_ns[keep],
            samples.dq[keep],
        )

    truth = CalibrationState(simulation.true_model.dh_table(), simulation.transform_world_to_camera,
                             simulation.marker_offsets_in_flange)
    space = ParameterSpace(truth, simulation.tracker.marker_names, delay=True)
    models = {
        h: MarkerMeasurementModel(simulation.nominal_model, observations(s), space)
        for h, s in shifted.items()
    }
    base = models[0.0]
    assert np.abs(base.velocities).max() > 0.1  # the arm moves: a real test of the column

    def predicted(model, delta=0.0):
        return model.predict(CalibrationState(truth.dh_table, truth.transform_world_to_camera,
                                              truth.marker_offsets, delta))

    # a residual delay delta means the angles at tracker time t are the log's at t - delay - delta
    numeric = (predicted(models[step]) - predicted(models[-step])).reshape(-1) / (2 * step)
    vector = space.pack(truth)
    analytic = base.jacobian(vector)[:, space.delay_index]
    assert np.abs(analytic).max() > 0.05  # m/s
    np.testing.assert_allclose(analytic, numeric, atol=1e-8)
    # all six theta-offset columns enter even when theta_offset_1 and _6 are fixed
    free = np.ones(space.size, dtype=bool)
    free[[space.index("theta_offset_1"), space.index("theta_offset_6")]] = False
    restricted = MarkerMeasurementModel(
        simulation.nominal_model, base.observations, space.with_free(free)
    )
    np.testing.assert_allclose(
        restricted.jacobian(vector, free_only=True)[:, -1], analytic, atol=1e-12
    )
    # first order, q0 - qdot delta, is good to micrometres for a millisecond
    first_order = predicted(base, 1e-3)
    assert np.abs(first_order - predicted(models[1e-3])).max() < 1e-5
    assert np.abs(first_order - predicted(base)).max() > 1e-4


def test_static_poses_fix_the_delay():
    settings = SimulationSettings(seed=4, sequence="static-poses", pose_count=60)
    simulation = simulate_dataset(settings)
    samples = build_samples(simulation.joints, simulation.tracker, 0.0)
    result = calibrate(samples, simulation.nominal_model)
    assert not result.delay_estimated and result.delay_residual_s is None
    assert result.identifiability.fixed_reasons["delay_residual"] == NO_VELOCITY_REASON
    assert result.samples_with_velocity == 0
    report = report_dict(result, delay_s=0.0)
    entry = next(p for p in report["parameters"] if p["name"] == "delay_residual")
    assert not entry["free"] and "static poses" in entry["fixed_reason"]
    assert report["delay_refinement"]["residual_s"] is None
    # without the log's (zero) velocities the static poses are no continuous motion either
    no_log = MarkerObservations(
        samples.q, samples.positions, tuple(samples.marker_names), samples.timestamps_ns
    )
    again = calibrate(no_log, simulation.nominal_model)
    assert again.delay_fixed_reason == NO_VELOCITY_REASON and again.velocity_source == "none"


def test_central_differences_stay_inside_continuous_stretches():
    period_ns = 10_000_000
    stamps = np.arange(40) * period_ns
    stamps[20:] += 5 * period_ns  # a joint gap / dropped frames between samples 19 and 20
    stamps = np.delete(stamps, 30)  # one dropped frame
    t = stamps * 1e-9
    q = np.stack([np.sin(t * (j + 1)) for j in range(6)], axis=1)
    dq = central_difference_velocities(q, stamps)
    missing = np.flatnonzero(np.isnan(dq).any(axis=1))
    assert missing.tolist() == [0, 19, 20, 29, 30, 38]
    usable = np.isfinite(dq).all(axis=1)
    exact = np.stack([(j + 1) * np.cos(t * (j + 1)) for j in range(6)], axis=1)
    np.testing.assert_allclose(
        dq[usable], exact[usable], atol=4e-3
    )  # h^2 w^3 / 6 = 3.6e-3 for w = 6 rad/s
    with pytest.raises(ValueError, match="dq must have shape"):
        MarkerObservations(q, np.zeros((39, 1, 3)), ("m",), stamps, dq[:5])


def test_calibrate_logs_rebuilds_the_samples_for_a_large_residual(run):
    """A 10 ms synchronisation error: the first-order fit alone is biased by several microseconds
    (2-3 sigma); rebuilding the samples at the corrected delay takes that out."""
    from powerball_pin.calibration.from_logs import RESAMPLE_THRESHOLD_S, calibrate_logs

    settings, simulation = run
    wrong = settings.delay_s - 0.010
    single = calibrate(
        build_samples(simulation.joints, simulation.tracker, wrong), simulation.nominal_model
    )
    calibration = calibrate_logs(
        simulation.joints, simulation.tracker, simulation.nominal_model, wrong
    )
    assert calibration.resampled and abs(calibration.delay_s - wrong) > RESAMPLE_THRESHOLD_S
    result = calibration.result
    refined = calibration.delay_s + result.delay_residual_s
    single_refined = wrong + single.delay_residual_s
    assert abs(refined - settings.delay_s) < 2 * result.delay_residual_std_s
    assert abs(refined - settings.delay_s) < abs(single_refined - settings.delay_s)
    assert result.holdout_after.rms <= single.holdout_after.rms
    # a small residual is not worth a second calibration
    exact = calibrate_logs(
        simulation.joints, simulation.tracker, simulation.nominal_model, settings.delay_s
    )
    assert not exact.resampled and exact.delay_s == settings.delay_s
