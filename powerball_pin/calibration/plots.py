"""PNG plots like the thesis's figures 6.1-6.5 (matplotlib, Agg backend: no display needed).

``cpa_axes.png`` (6.1: marker tracks per joint segment and the fitted axes),
``parameter_convergence.png`` (6.2: DH changes per iteration),
``per_axis.png`` (6.3: measured x, y, z against FK before and after),
``tracks_3d.png`` (6.4: measured track against FK), ``error_per_iteration.png`` (6.5).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from .measurement_model import MarkerMeasurementModel
from .pipeline import CalibrationResult


def write_plots(result: CalibrationResult, directory: str | Path) -> dict[str, Path]:
    out = Path(directory)
    paths: dict[str, Path] = {}
    observations = result.observations
    model = MarkerMeasurementModel(result.nominal, observations, result.space)
    measured = model.measured
    # "before" on the samples as given (no residual delay), like errors_before; same rows as ``model``
    given = result.input_observations if result.input_observations is not None else observations
    before = MarkerMeasurementModel(result.nominal, given, result.space).predict(
        result.space.unpack(result.baseline_vector))
    after = model.predict(result.state)
    first = model.marker_index == 0
    times = observations.times_s()[model.sample_index]

    if result.cpa is not None and result.cpa.axes:
        fig = plt.figure(figsize=(7, 6))
        ax = fig.add_subplot(projection="3d")
        for j, axis in sorted(result.cpa.axes.items()):
            rows = np.arange(axis.segment.start, axis.segment.stop)
            k = observations.marker_names.index(axis.marker)
            points = observations.positions[rows, k]
            ax.plot(*points.T, ".", ms=1.5, label=f"joint {j + 1}")
            line = axis.point + np.outer([-0.3, 0.3], axis.direction)
            ax.plot(*line.T, "k-", lw=1)
        ax.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)", title="Circle Point Analysis: tracks and axes (camera)")
        ax.legend(fontsize=7)
        paths["cpa_axes"] = out / "cpa_axes.png"
        fig.savefig(paths["cpa_axes"], dpi=110)
        plt.close(fig)

    history = np.array(result.training_solver.history_vectors + result.solver.history_vectors)
    free_dh = np.flatnonzero(result.space.free[:24])
    fig, ax = plt.subplots(figsize=(8, 4.5))
    start = result.space.pack(result.start_state)
    for i in free_dh:
        scale = 1e3 if result.space.unit(i) == "m" else np.degrees(1.0)
        ax.plot((history[:, i] - start[i]) * scale, lw=1, label=result.space.names[i])
    ax.set(xlabel="iteration (training fit, then final fit)", ylabel="change from nominal (mm or deg)",
           title="Parameter convergence")
    ax.legend(fontsize=6, ncol=3)
    fig.tight_layout()
    paths["parameter_convergence"] = out / "parameter_convergence.png"
    fig.savefig(paths["parameter_convergence"], dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for c, (ax, label) in enumerate(zip(axes, "xyz", strict=True)):
        ax.plot(times[first], measured[first, c], ".", ms=2, color="tab:red", label="tracker")
        ax.plot(times[first], before[first, c], "-", lw=0.8, color="tab:gray", label="FK nominal")
        ax.plot(times[first], after[first, c], "-", lw=0.8, color="tab:blue", label="FK calibrated")
        ax.set_ylabel(f"{label} (m)")
    axes[0].legend(fontsize=7)
    axes[0].set_title(f"Marker {observations.marker_names[0]} (camera frame): measured vs FK")
    axes[-1].set_xlabel("time (s)")
    paths["per_axis"] = out / "per_axis.png"
    fig.savefig(paths["per_axis"], dpi=110)
    plt.close(fig)

    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*measured[first].T, "r-", lw=0.8, label="tracker")
    ax.plot(*after[first].T, "b-", lw=0.8, label="FK calibrated")
    ax.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)", title="Track vs FK")
    ax.legend(fontsize=7)
    paths["tracks_3d"] = out / "tracks_3d.png"
    fig.savefig(paths["tracks_3d"], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 4))
    rms = np.array(result.training_solver.history_rms + result.solver.history_rms) * 1e3
    ax.semilogy(rms, "o-")
    ax.set(xlabel="iteration (training fit, then final fit)", ylabel="RMS error (mm)", title="Error per iteration")
    ax.grid(True, which="both", alpha=0.3)
    paths["error_per_iteration"] = out / "error_per_iteration.png"
    fig.savefig(paths["error_per_iteration"], dpi=110)
    plt.close(fig)
    return paths
