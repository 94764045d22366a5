"""Which PNG plots a calibration gets, without Matplotlib: the names :mod:`.plots` draws and how
:mod:`.plot_jobs` shares them between worker processes."""

from __future__ import annotations

from .result import CalibrationResult

SERIES_PLOTS = ("per_axis", "error_histogram", "track_errors")
"""The plots drawn from ``plots.error_series`` (the predictions of every marker position)."""
FIT_PLOTS = ("parameter_convergence", "error_per_iteration", "cpa_axes")
"""The plots drawn from the fit's history and the circle-point analysis alone."""


def plot_names(result: CalibrationResult) -> list[str]:
    """The plots ``plots.write_plots`` draws for ``result``: all of :data:`SERIES_PLOTS` and
    :data:`FIT_PLOTS`, ``cpa_axes`` only when the calibration has a circle-point analysis.

    Args:
        result: the calibration.

    Returns:
        Plot names (the PNG file stems), in drawing order.
    """
    has_cpa = result.cpa is not None and bool(result.cpa.axes)
    return [name for name in SERIES_PLOTS + FIT_PLOTS if name != "cpa_axes" or has_cpa]
