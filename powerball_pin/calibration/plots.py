"""PNG plots of a calibration, drawn with ``matplotlib.figure.Figure`` (no pyplot, the user's
backend untouched).

* ``per_axis.png``: the error of every seen marker position over time, per
  camera axis, in mm: measured minus nominal fit (nominal DH, camera pose
  and marker offsets fitted with them: the "before" of ``powerball
  calibrate``) and measured minus calibrated; held-out time blocks shaded;
  every run of motion labelled with the joint(s) that moved (``J2``, ``J2+J3``,
  :mod:`.joint_motion`);
* ``error_histogram.png``: the distribution of the error norms before and after;
* ``parameter_convergence.png``: each free parameter's distance from its
  final value over the iterations (training fit, then final fit), in units
  of its standard deviation, one panel per group (DH lengths, DH angles,
  camera, markers, delay), each with its own legend;
* ``cpa_axes.png``: Circle Point Analysis tracks and the fitted axes (thesis fig. 6.1), at equal
  scale on the three axes so the axis geometry can be judged;
* ``track_errors.png``: |error| along each joint's track against that joint's angle, nominal
  fit and calibrated, one panel per joint (it replaces fig. 6.4's 3D track, where measured and
  fitted tracks coincide at the arm's scale);
* ``error_per_iteration.png``: the RMS error of the nominal fit, then per iteration of the final
  fit, on a plain mm axis (fig. 6.5).

A ``Figure`` made directly (not through ``pyplot``) renders with the Agg
canvas on ``savefig`` and is not registered with pyplot, so writing the
plots neither opens a window nor changes ``matplotlib.get_backend()``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter
from numpy.typing import NDArray

from ..errors import CalibrationError
from .joint_motion import moving_joint_runs
from .measurement_model import MarkerMeasurementModel
from .pipeline import CalibrationResult
from .plot_names import SERIES_PLOTS, plot_names

NOMINAL_COLOR = "tab:red"
CALIBRATED_COLOR = "tab:blue"
HELD_OUT_COLOR = "0.85"
GROUPS = (("DH lengths (d, a)", "dh_length"), ("DH angles (theta offset, alpha)", "dh_angle"),
          ("camera pose", "camera"), ("marker offsets", "marker"), ("residual delay", "delay"))
DPI = 110
PLOT_MAX_POINTS = 200_000
"""Points per series of the scatter and track plots at most: a figure 1,100 pixels wide shows no
more, and matplotlib's time and memory grow with every point (1 M samples x 3 markers took tens of
seconds). Thinning keeps every s-th point and, in the error plots, the largest errors."""
EXTREME_POINTS = 2_000
"""Largest errors per axis kept by the thinning, so outliers stay visible."""
TRACK_POINTS = 20_000
"""Points per series and panel of ``track_errors.png`` at most (panels are a third as wide)."""
MAX_RUN_LABELS = 60
"""Motion runs labelled in ``per_axis.png`` at most (the longest ones beyond that)."""


def _save(fig: Figure, path: Path) -> Path:
    fig.savefig(path, dpi=DPI)
    return path


def thinned_rows(count: int, limit: int = PLOT_MAX_POINTS,
                 magnitude: NDArray[np.float64] | None = None) -> NDArray[np.intp]:
    """Rows of a series of ``count`` points to draw: all within ``limit``, else every s-th row
    (s = ceil(count / limit)) and, with ``magnitude`` (count,), the :data:`EXTREME_POINTS` rows of
    the largest magnitude, sorted.

    Args:
        count: points in the series.
        limit: points drawn at most (plus the extremes).
        magnitude: e.g. |error| per point; its largest entries are always drawn.

    Returns:
        Sorted row indices.
    """
    if count <= limit:
        return np.arange(count)
    rows = np.arange(0, count, -(-count // limit))
    if magnitude is not None:
        extreme = np.argpartition(magnitude, count - EXTREME_POINTS)[count - EXTREME_POINTS:]
        rows = np.union1d(rows, extreme)
    return rows


def _held_out_spans(
    times: NDArray[np.float64], held_out: NDArray[np.intp] | None
) -> list[tuple[float, float]]:
    """Time intervals (s) of contiguous held-out samples."""
    if held_out is None or len(held_out) == 0:
        return []
    held = np.sort(np.asarray(held_out))
    breaks = np.flatnonzero(np.diff(held) > 1)
    starts = np.r_[held[0], held[breaks + 1]]
    ends = np.r_[held[breaks], held[-1]]
    return [(float(times[a]), float(times[b])) for a, b in zip(starts, ends, strict=True)]


def _group_of(result: CalibrationResult, index: int) -> str:
    kind = result.space.kind(index)
    if kind == "dh":
        return "dh_angle" if result.space.unit(index) == "rad" else "dh_length"
    return "camera" if kind.startswith("camera") else kind


def _label_runs(ax: Any, result: CalibrationResult, sample_times: NDArray[np.float64]) -> None:
    """Mark each run of motion (:func:`.joint_motion.moving_joint_runs`) on a time axis: a thin
    line at its start and its joint label (``J2``) centred over it at the top of the panel."""
    runs = moving_joint_runs(result.observations.q)
    if len(runs) > MAX_RUN_LABELS:
        runs = sorted(sorted(runs, key=lambda run: run.start - run.stop)[:MAX_RUN_LABELS],
                      key=lambda run: run.start)
    transform = ax.get_xaxis_transform()  # x in data (s), y in axes fraction
    for run in runs:
        start, end = float(sample_times[run.start]), float(sample_times[run.stop - 1])
        ax.axvline(start, color="0.55", lw=0.5, ls=":")
        ax.text((start + end) / 2, 0.97, run.label, transform=transform, ha="center", va="top",
                fontsize=7, color="0.2", gid="joint-label",
                bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8})


def plot_errors_over_time(result: CalibrationResult, errors_before: NDArray, errors_after: NDArray,
                          times: NDArray[np.float64], sample_times: NDArray[np.float64]) -> Figure:
    """Per-axis errors (mm) over time, nominal fit and calibrated, held-out blocks shaded.

    Above :data:`PLOT_MAX_POINTS` positions each panel draws every s-th position and the largest
    errors of that axis (:func:`thinned_rows`).

    Args:
        result: the calibration.
        errors_before: (V, 3) measured minus the nominal fit, m, camera frame.
        errors_after: (V, 3) measured minus calibrated, m.
        times: (V,) time of each position, s.
        sample_times: (N,) time of each sample, s (for the held-out spans).

    Returns:
        The figure (three panels, x, y, z).
    """
    fig = Figure(figsize=(10, 7.5))  # fixed margins, room for the legend on the right
    axes = fig.subplots(3, 1, sharex=True)
    fig.subplots_adjust(left=0.08, right=0.8, bottom=0.07, top=0.95, hspace=0.12)
    spans = _held_out_spans(sample_times, result.held_out_indices)
    for c, (ax, label) in enumerate(zip(axes, "xyz", strict=True)):
        for k, (start, end) in enumerate(spans):
            ax.axvspan(
                start, end, color=HELD_OUT_COLOR, lw=0, label="held-out samples" if k == 0 else None
            )
        rows = thinned_rows(len(times), magnitude=np.abs(errors_before[:, c]))
        ax.plot(
            times[rows],
            errors_before[rows, c] * 1e3,
            ".",
            ms=1.5,
            color=NOMINAL_COLOR,
            label="measured - nominal fit",
        )
        rows = thinned_rows(len(times), magnitude=np.abs(errors_after[:, c]))
        ax.plot(
            times[rows],
            errors_after[rows, c] * 1e3,
            ".",
            ms=1.5,
            color=CALIBRATED_COLOR,
            label="measured - calibrated",
        )
        ax.axhline(0.0, color="0.3", lw=0.6)
        ax.set_ylabel(f"{label} error (mm)")
        ax.grid(True, alpha=0.3)
        _label_runs(ax, result, sample_times)
    axes[0].legend(
        loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, markerscale=6, borderaxespad=0
    )
    axes[0].set_title(
        "Marker position errors per camera axis, all markers (RMS "
        f"{result.errors_before.rms * 1e3:.3f} "
        f"mm nominal -> {result.errors_after.rms * 1e3:.3f} mm calibrated)"
    )
    axes[-1].set_xlabel("time (s)")
    return fig


def plot_error_histogram(
    result: CalibrationResult, errors_before: NDArray, errors_after: NDArray
) -> Figure:
    """Histograms of the error norms (mm) before and after.

    Args:
        result: the calibration (for the legend's RMS and maximum).
        errors_before: (V, 3) m.
        errors_after: (V, 3) m.

    Returns:
        The figure (60 bins up to the 99.5th percentile, the last bin holding the rest).
    """
    before = np.linalg.norm(errors_before, axis=1) * 1e3
    after = np.linalg.norm(errors_after, axis=1) * 1e3
    top = float(np.percentile(np.r_[before, after], 99.5)) if before.size else 1.0
    bins = np.linspace(0.0, max(top, 1e-6), 60)
    fig = Figure(figsize=(8, 4.5))
    ax = fig.subplots()
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.12, top=0.92)
    ax.hist(
        np.clip(before, 0, top),
        bins.tolist(),
        histtype="bar",
        rwidth=1.0,
        alpha=0.5,
        color=NOMINAL_COLOR,
        label=f"nominal fit: RMS {result.errors_before.rms * 1e3:.3f} mm, max "
              f"{result.errors_before.maximum * 1e3:.2f}",
    )
    ax.hist(
        np.clip(after, 0, top),
        bins.tolist(),
        histtype="bar",
        rwidth=1.0,
        alpha=0.5,
        color=CALIBRATED_COLOR,
        label=f"calibrated: RMS {result.errors_after.rms * 1e3:.3f} mm, max "
              f"{result.errors_after.maximum * 1e3:.2f}",
    )
    ax.set(
        xlabel=f"|measured - predicted| (mm; the last bin holds everything above {top:.2f})",
        ylabel="marker positions",
        title="Error distribution before and after calibration",
    )
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    return fig


def plot_parameter_convergence(result: CalibrationResult) -> Figure:
    """(value_k - final) / sigma per free parameter over the iterations, one panel per group.

    Args:
        result: the calibration (the histories of the training and the final fit).

    Returns:
        The figure (symlog axes, one legend per panel).
    """
    history = np.array(result.training_solver.history_vectors + result.solver.history_vectors)
    free = np.flatnonzero(result.space.free)
    groups = [
        (title, [i for i in free if _group_of(result, int(i)) == key]) for title, key in GROUPS
    ]
    groups = [(title, members) for title, members in groups if members]
    # plain tick labels, not mathtext (fixed margins in every figure here, not the constrained
    # layout: the same figures at about 0.6-0.8x the time, docs/benchmarks.md)
    height = 2.6 * len(groups) + 0.6
    fig = Figure(figsize=(11, height))
    axes = np.atleast_1d(fig.subplots(len(groups), 1, sharex=True))
    fig.subplots_adjust(left=0.075, right=0.75, bottom=0.55 / height, top=1 - 0.6 / height,
                        hspace=0.3)
    boundary = len(result.training_solver.history_vectors) - 0.5
    colors = [f"C{k}" for k in range(10)]
    styles = ("-", "--", ":")
    for ax, (title, members) in zip(axes, groups, strict=True):
        for n, i in enumerate(members):
            sigma = result.std[i] if np.isfinite(result.std[i]) and result.std[i] > 0 else 1.0
            ax.plot(
                (history[:, i] - result.vector[i]) / sigma,
                styles[n // 10 % 3],
                color=colors[n % 10],
                lw=1.2,
                label=result.space.names[i],
            )
        ax.axvline(boundary, color="0.4", lw=0.8, ls="--")
        ax.set_yscale("symlog", linthresh=1.0)
        ax.yaxis.set_major_formatter(FuncFormatter(_plain_tick))
        ax.axhspan(-1, 1, color="0.9", lw=0)
        ax.set_ylabel("(value - final) / sigma")
        ax.set_title(title, fontsize=10, loc="left")
        ax.legend(
            loc="upper left",
            bbox_to_anchor=(1.01, 1.0),
            fontsize=7,
            ncol=1 + len(members) // 9,
            borderaxespad=0,
        )
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel(
        "iteration (training fit | final fit); shaded: within one standard deviation of the result"
    )
    fig.suptitle("Parameter convergence in units of each parameter's standard deviation")
    return fig


def _plain_tick(value: float, _position: Any) -> str:
    """A symlog tick as plain text (``-100``, ``0``, ``1e+04``), no mathtext to lay out."""
    return f"{value:g}"


def plot_cpa_axes(result: CalibrationResult) -> Figure:
    """Circle Point Analysis tracks and the fitted axes in the camera frame (thesis fig. 6.1).

    Args:
        result: a calibration with its analysis.

    Returns:
        The 3D figure.

    Raises:
        CalibrationError: the result has no circle-point analysis.
    """
    observations = result.observations
    if result.cpa is None:
        raise CalibrationError("the calibration result has no circle-point analysis to plot")
    cpa = result.cpa
    fig = Figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    fig.subplots_adjust(left=0.02, right=0.95, bottom=0.04, top=0.95)
    for j, axis in sorted(cpa.axes.items()):
        rows = np.arange(axis.segment.start, axis.segment.stop)
        rows = rows[thinned_rows(rows.size)]
        k = observations.marker_names.index(axis.marker)
        ax.plot(
            *observations.positions[rows, k].T,
            ".",
            ms=1.5,
            color=f"C{j}",
            label=f"joint {j + 1} track",
        )
        line = axis.point + np.outer([-0.3, 0.3], axis.direction)
        ax.plot(*line.T, "-", color=f"C{j}", lw=1.5)
        ax.text(*line[1], f"J{j + 1}", color=f"C{j}")
    ax.set(
        xlabel="x (m)",
        ylabel="y (m)",
        zlabel="z (m)",
        title="Circle Point Analysis: tracks and axes (camera), equal scale",
    )
    _equal_scale(ax)
    ax.legend(fontsize=7, loc="upper left")
    return fig


def _equal_scale(ax: Any) -> None:
    """The same metres per unit length on the three axes of a 3D plot: equal limit ranges
    around the drawn data's centre and a cubic box."""
    limits = np.array([ax.get_xlim3d(), ax.get_ylim3d(), ax.get_zlim3d()])
    centre, half = limits.mean(axis=1), float(np.ptp(limits, axis=1).max()) / 2
    ax.set_xlim3d(centre[0] - half, centre[0] + half)
    ax.set_ylim3d(centre[1] - half, centre[1] + half)
    ax.set_zlim3d(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1.0, 1.0, 1.0))


def plot_track_errors(result: CalibrationResult, errors_before: NDArray, errors_after: NDArray,
                      sample_index: NDArray[np.intp]) -> Figure:
    """|error| (mm) along each joint's track against that joint's angle (rad), nominal fit and
    calibrated: one panel per joint that moved alone, a last panel for the runs where several
    joints moved together (against time). Replaces the 3D track plot, whose measured and fitted
    tracks coincide at the scale of the arm.

    Args:
        result: the calibration (its samples' joint angles).
        errors_before: (V, 3) measured minus the nominal fit, m.
        errors_after: (V, 3) measured minus calibrated, m.
        sample_index: (V,) the sample of each position.

    Returns:
        The figure; each panel titled ``joint n moving`` (or ``several joints moving``).
    """
    q = result.observations.q
    runs = moving_joint_runs(q)
    by_sample = np.full(q.shape[0], -1)
    for k, run in enumerate(runs):
        by_sample[run.start:run.stop] = k
    run_of = by_sample[sample_index]
    single = sorted({run.joints[0] for run in runs if len(run.joints) == 1})
    several = [k for k, run in enumerate(runs) if len(run.joints) > 1]
    panels: list[tuple[str, NDArray[np.bool_], NDArray[np.float64], str]] = []
    for j in single:
        rows = np.isin(run_of, [k for k, run in enumerate(runs) if run.joints == (j,)])
        panels.append((f"joint {j + 1} moving", rows, q[sample_index, j], f"q{j + 1} (rad)"))
    if several:
        rows = np.isin(run_of, several)
        names = ", ".join(sorted({runs[k].label for k in several}))
        panels.append((f"several joints moving ({names})", rows,
                       result.observations.times_s()[sample_index], "time (s)"))
    if not panels:
        panels.append(("all positions", np.ones(run_of.size, dtype=bool),
                       np.arange(run_of.size, dtype=float), "marker position"))
    columns = min(3, len(panels))
    lines = -(-len(panels) // columns)
    # fixed margins, not the constrained layout: the same look for simple panels at 0.6x the time
    height = 2.8 * lines + 0.6
    fig = Figure(figsize=(4 * columns + 1, height))
    axes = np.atleast_1d(fig.subplots(lines, columns, squeeze=False)).ravel()
    fig.subplots_adjust(left=0.06, right=0.985, bottom=0.6 / height, top=1 - 0.65 / height,
                        wspace=0.22, hspace=0.55)
    before = np.linalg.norm(errors_before, axis=1) * 1e3
    after = np.linalg.norm(errors_after, axis=1) * 1e3
    for ax, (title, rows, x, xlabel) in zip(axes, panels, strict=False):
        members = np.flatnonzero(rows)
        for values, color, label in ((before, NOMINAL_COLOR, "nominal fit"),
                                     (after, CALIBRATED_COLOR, "calibrated")):
            shown = members[thinned_rows(members.size, TRACK_POINTS, values[members])]
            ax.plot(x[shown], values[shown], ".", ms=1.5, color=color, label=label)
        ax.set_title(title, fontsize=10)
        ax.set(xlabel=xlabel, ylabel="|error| (mm)")
        ax.set_ylim(bottom=0.0)
        ax.grid(True, alpha=0.3)
    for ax in axes[len(panels):]:
        ax.set_visible(False)
    axes[0].legend(fontsize=7, markerscale=6)
    fig.suptitle("Error along each joint's track: measured - nominal fit and - calibrated")
    return fig


def plot_error_per_iteration(result: CalibrationResult) -> Figure:
    """The RMS error (mm, all samples) of the nominal fit, of the final fit's start (the training
    fit's result) and after each iteration of the final fit (thesis fig. 6.5): one point per
    iteration the summary counts (``result.solver.iterations``; the restart of each robust-scale
    stage is the same vector and not repeated).

    Args:
        result: the calibration.

    Returns:
        The figure (linear mm axis from 0).
    """
    vectors, rms = result.solver.history_vectors, result.solver.history_rms
    kept = [0] + [k for k in range(1, len(vectors)) if not np.array_equal(vectors[k],
                                                                          vectors[k - 1])]
    values = np.r_[result.errors_before.rms, np.asarray(rms)[kept]] * 1e3
    fig = Figure(figsize=(7, 4))
    ax = fig.subplots()
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.13, top=0.91)
    ax.plot([0], values[:1], "s", color=NOMINAL_COLOR, ms=7,
            label="nominal (camera, markers fitted)")
    ax.plot(np.arange(1, values.size), values[1:], "o-", color=CALIBRATED_COLOR,
            label="final fit (start: the training fit's result)")
    for x, value in enumerate(values):
        ax.annotate(f"{value:.3f}", (x, value), textcoords="offset points", xytext=(0, 6),
                    ha="center", fontsize=7)
    ax.set_xticks(np.arange(values.size), ["nominal", "start"]
                  + [str(k) for k in range(1, values.size - 1)])
    ax.set_ylim(0.0, float(values.max()) * 1.15)
    ax.ticklabel_format(axis="y", style="plain", useOffset=False)
    ax.set(xlabel="iteration of the final fit", ylabel="RMS error (mm)",
           title=f"Error per iteration ({values.size - 2} iterations)")
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    return fig


def error_series(result: CalibrationResult) -> dict[str, NDArray[Any]]:
    """The errors the plots show, over the seen marker positions (rows of the pipeline's measurement
    model).

    Args:
        result: the calibration.

    Returns:
        ``measured`` (V, 3) camera frame, m; ``before`` / ``after`` (V, 3) the nominal fit's and
        the calibrated predictions, m; ``times`` (V,) s of each position; ``sample_times`` (N,) s
        of each sample (all float64); ``first`` (V,) bool, True on the rows of the first marker;
        ``sample_index`` (V,) the sample of each position.
    """
    observations = result.observations
    model = MarkerMeasurementModel(result.nominal, observations, result.space)
    measured = model.measured
    # "before" on the samples as given (no residual delay), like errors_before; same rows as
    # ``model``
    given = result.input_observations if result.input_observations is not None else observations
    before = MarkerMeasurementModel(result.nominal, given, result.space).predict(
        result.space.unpack(result.baseline_vector))
    after = model.predict(result.state)
    sample_times = observations.times_s()
    return {
        "measured": measured,
        "before": before,
        "after": after,
        "times": sample_times[model.sample_index],
        "sample_times": sample_times,
        "first": model.marker_index == 0,
        "sample_index": model.sample_index,
    }


def write_plots(result: CalibrationResult, directory: str | Path,
                names: Sequence[str] | None = None) -> dict[str, Path]:
    """Write the PNG plots (see the module docstring) into ``directory``, in this process
    (:func:`.plot_jobs.start_plots` draws them in worker processes).

    Args:
        result: the calibration.
        directory: an existing directory.
        names: the plots to draw (default :func:`.plot_names.plot_names`); the error series are
            computed only when one of :data:`.plot_names.SERIES_PLOTS` is among them.

    Returns:
        Their paths by name (``per_axis``, ``error_histogram``, ...).

    Raises:
        OSError: a file cannot be written.
        CalibrationError: a name is not one of :func:`.plot_names.plot_names`.
    """
    out = Path(directory)
    wanted = plot_names(result) if names is None else list(names)
    unknown = sorted(set(wanted) - set(plot_names(result)))
    if unknown:
        raise CalibrationError(f"no plot named {', '.join(unknown)} for this calibration; "
                               f"known: {', '.join(plot_names(result))}")
    figures: dict[str, Callable[[], Figure]] = {
        "parameter_convergence": lambda: plot_parameter_convergence(result),
        "error_per_iteration": lambda: plot_error_per_iteration(result),
        "cpa_axes": lambda: plot_cpa_axes(result),
    }
    if set(wanted) & set(SERIES_PLOTS):
        e = error_series(result)
        before, after = e["measured"] - e["before"], e["measured"] - e["after"]
        figures["per_axis"] = lambda: plot_errors_over_time(result, before, after, e["times"],
                                                            e["sample_times"])
        figures["error_histogram"] = lambda: plot_error_histogram(result, before, after)
        figures["track_errors"] = lambda: plot_track_errors(result, before, after,
                                                            e["sample_index"])
    return {name: _save(figures[name](), out / f"{name}.png") for name in wanted}
