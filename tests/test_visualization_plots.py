"""Calibration plots: the plotted errors are the pipeline's, held-out blocks are marked, the backend
is untouched."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from matplotlib.colors import to_rgba
from PIL import Image

from powerball_pin.calibration.joint_motion import moving_joint_runs
from powerball_pin.calibration.pipeline import calibrate
from powerball_pin.calibration.plots import (
    error_series,
    plot_cpa_axes,
    plot_error_histogram,
    plot_error_per_iteration,
    plot_errors_over_time,
    plot_parameter_convergence,
    plot_track_errors,
    write_plots,
)
from powerball_pin.calibration.synthetic import (
    ANGLE_STD,
    DEFAULT_CAMERA_POSE,
    DEFAULT_MARKER_OFFSETS,
    LENGTH_STD,
    SyntheticTruth,
    joint_by_joint_configurations,
    synthetic_observations,
)
from powerball_pin.model.model_file import default_model
from powerball_pin.model.perturbation import perturbed_model


@pytest.fixture(scope="module")
def result():
    rng = np.random.default_rng(0)
    nominal = default_model()
    truth = SyntheticTruth(
        perturbed_model(nominal, rng, LENGTH_STD, ANGLE_STD, distribution="gaussian"),
        DEFAULT_CAMERA_POSE,
        DEFAULT_MARKER_OFFSETS,
        1e-4,
    )
    q = joint_by_joint_configurations(
        nominal, start=np.array([0, 0.5, 1.0, 0, 0.8, 0]), samples_per_sweep=60
    )
    return calibrate(synthetic_observations(truth, q, rng), nominal)


def _rms(errors: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(errors**2, axis=1))))


def test_per_axis_plot_shows_the_errors_calibrate_reports_and_marks_held_out_samples(result):
    e = error_series(result)
    before, after = e["measured"] - e["before"], e["measured"] - e["after"]
    assert _rms(before) == pytest.approx(result.errors_before.rms, rel=1e-9)
    assert _rms(after) == pytest.approx(result.errors_after.rms, rel=1e-9)
    fig = plot_errors_over_time(result, before, after, e["times"], e["sample_times"])
    axes = fig.axes[:3]
    for c, ax in enumerate(axes):
        nominal, calibrated = (
            line for line in ax.get_lines() if line.get_label().startswith("measured")
        )
        np.testing.assert_allclose(
            nominal.get_ydata(), before[:, c] * 1e3
        )  # mm, measured minus nominal fit
        np.testing.assert_allclose(calibrated.get_ydata(), after[:, c] * 1e3)
    # shaded spans cover exactly the held-out sample times
    spans = (
        [p.get_x() for p in axes[0].patches],
        [p.get_x() + p.get_width() for p in axes[0].patches],
    )
    held = e["sample_times"][result.held_out_indices]
    inside = np.zeros(e["sample_times"].size, dtype=bool)
    for start, end in zip(*spans, strict=True):
        inside |= (e["sample_times"] >= start) & (e["sample_times"] <= end)
    assert result.holdout_samples > 0 and np.array_equal(
        np.flatnonzero(inside), np.sort(result.held_out_indices)
    )
    assert held.size == result.holdout_samples


def test_histogram_counts_every_position_before_and_after(result):
    e = error_series(result)
    fig = plot_error_histogram(result, e["measured"] - e["before"], e["measured"] - e["after"])
    ax = fig.axes[0]
    assert len(ax.containers) == 2  # before, after
    for container in ax.containers:
        assert sum(bar.get_height() for bar in container) == result.observations.measurement_count
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert f"RMS {result.errors_before.rms * 1e3:.3f} mm" in texts[0]
    assert f"RMS {result.errors_after.rms * 1e3:.3f} mm" in texts[1]


def test_parameter_convergence_is_in_sigma_units_in_groups_with_distinct_styles(result):
    fig = plot_parameter_convergence(result)
    history = np.array(result.training_solver.history_vectors + result.solver.history_vectors)
    names = list(result.space.names)
    plotted = 0
    for ax in fig.axes:
        lines = [line for line in ax.get_lines() if not line.get_label().startswith("_")]
        styles = {(to_rgba(line.get_color()), line.get_linestyle()) for line in lines}
        assert len(styles) == len(lines), f"{ax.get_title()}: repeated colour and style"
        assert len(lines) <= 30
        for line in lines:
            i = names.index(line.get_label())
            np.testing.assert_allclose(
                line.get_ydata(), (history[:, i] - result.vector[i]) / result.std[i]
            )
            assert line.get_ydata()[-1] == pytest.approx(0.0, abs=1e-12)
        plotted += len(lines)
    assert plotted == int(result.space.free.sum())
    assert [ax.get_title(loc="left") for ax in fig.axes][:2] == [
        "DH lengths (d, a)",
        "DH angles (theta offset, alpha)",
    ]


def test_write_plots_leaves_the_backend_and_pyplot_alone(result, tmp_path):
    paths = write_plots(result, tmp_path)
    assert set(paths) == {"per_axis", "error_histogram", "parameter_convergence", "track_errors",
                          "error_per_iteration", "cpa_axes"}
    for path in paths.values():
        with Image.open(path) as image:
            assert image.format == "PNG" and image.size[0] > 500
    script = (
        "import sys, matplotlib\n"
        "matplotlib.use('svg')\n"
        "import powerball_pin.calibration.plots as plots\n"
        "from matplotlib.figure import Figure\n"
        "plots._save(Figure(), __import__('pathlib').Path(sys.argv[1]))\n"
        "assert matplotlib.get_backend() == 'svg', matplotlib.get_backend()\n"
        "assert 'matplotlib.pyplot' not in sys.modules\n"
    )
    completed = subprocess.run(
        [sys.executable, "-c", script, str(tmp_path / "x.png")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert completed.returncode == 0, completed.stderr
    with Image.open(tmp_path / "x.png") as image:
        assert image.format == "PNG"


def test_runs_are_the_joints_the_sequence_moved(result):
    """joint_by_joint_configurations sweeps joint 1, then 2, ... 6: six runs, one joint each."""
    runs = moving_joint_runs(result.observations.q)
    assert [run.joints for run in runs] == [(j,) for j in range(6)]
    for run in runs:
        q = result.observations.q[run.start:run.stop]
        assert np.ptp(q[:, run.joints[0]]) > 0.1
        assert np.ptp(np.delete(q, run.joints[0], axis=1), axis=0).max() < 1e-9
    mixed = np.zeros((40, 6))
    mixed[10:30, 1] = mixed[10:30, 2] = np.linspace(0.0, 1.0, 20)  # q[10] = 0 ... q[29] = 1
    mixed[30:, 1] = mixed[30:, 2] = 1.0
    assert [(run.label, run.start, run.stop) for run in moving_joint_runs(mixed)] == [
        ("J2+J3", 10, 30)
    ]


def test_per_axis_plot_labels_every_run_with_its_joint(result):
    e = error_series(result)
    fig = plot_errors_over_time(result, e["measured"] - e["before"], e["measured"] - e["after"],
                                e["times"], e["sample_times"])
    runs = moving_joint_runs(result.observations.q)
    for ax in fig.axes[:3]:
        labels = [t for t in ax.texts if t.get_gid() == "joint-label"]
        assert [t.get_text() for t in labels] == [f"J{j}" for j in range(1, 7)]
        for text, run in zip(labels, runs, strict=True):  # centred over the run's time span
            times = e["sample_times"][[run.start, run.stop - 1]]
            assert times[0] < text.get_position()[0] < times[1]


def test_track_errors_panel_per_joint_against_its_angle(result):
    e = error_series(result)
    before, after = e["measured"] - e["before"], e["measured"] - e["after"]
    fig = plot_track_errors(result, before, after, e["sample_index"])
    titles = [ax.get_title() for ax in fig.axes if ax.get_visible()]
    assert titles == [f"joint {j} moving" for j in range(1, 7)]
    runs = moving_joint_runs(result.observations.q)
    ax, run = fig.axes[2], runs[2]  # joint 3: x = q3 of each drawn position, y = its |error|
    nominal = next(line for line in ax.get_lines() if line.get_label() == "nominal fit")
    rows = np.flatnonzero((e["sample_index"] >= run.start) & (e["sample_index"] < run.stop))
    assert len(nominal.get_xdata()) == rows.size
    q3 = result.observations.q[e["sample_index"][rows], 2]
    np.testing.assert_allclose(nominal.get_xdata(), q3)
    np.testing.assert_allclose(nominal.get_ydata(), np.linalg.norm(before[rows], axis=1) * 1e3)


def test_error_per_iteration_starts_at_nominal_one_point_per_iteration(result):
    fig = plot_error_per_iteration(result)
    ax = fig.axes[0]
    nominal, fit = (line for line in ax.get_lines())
    assert nominal.get_ydata()[0] == pytest.approx(result.errors_before.rms * 1e3)
    assert len(fit.get_ydata()) == result.solver.iterations + 1  # its start, then each iteration
    assert fit.get_ydata()[-1] == pytest.approx(result.errors_after.rms * 1e3, rel=1e-6)
    assert ax.get_yscale() == "linear" and ax.get_ylim()[0] == 0.0
    fig.canvas.draw()
    assert ax.yaxis.get_offset_text().get_text() == ""  # no "1e-1" multiplier on the axis
    ticks = [t.get_text() for t in ax.get_xticklabels()]
    assert ticks[:2] == ["nominal", "start"] and ticks[-1] == str(result.solver.iterations)


def test_cpa_plot_has_equal_scale_on_its_three_axes(result):
    ax = plot_cpa_axes(result).axes[0]
    spans = [np.ptp(limits) for limits in (ax.get_xlim3d(), ax.get_ylim3d(), ax.get_zlim3d())]
    assert spans == pytest.approx([spans[0]] * 3, rel=1e-9)
    assert tuple(ax.get_box_aspect()) == pytest.approx(tuple([ax.get_box_aspect()[0]] * 3))
