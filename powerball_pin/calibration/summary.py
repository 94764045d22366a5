"""The printed summaries of a calibration: the short one ``powerball calibrate`` prints on the
terminal, and the full one its log file and ``powerball demo`` keep.

:func:`terminal_summary_lines` (issue 30) is at most :data:`TERMINAL_SUMMARY_LINES` lines, whatever
the calibration estimated: samples and fit, free and fixed parameters, the RMS error before and
after, the held-out error of the chosen model beside the geometric one on the same samples, the
terms estimated beyond the geometry and why (the test, its p-values), their values, the
repeatability, the residual delay, the DH changes of the free values and the warnings (the first,
and how many more). The standard deviations of the DH changes and every step and iteration are in
the full summary (:func:`summary_lines`), written to ``calibrate.log``, and in ``report.json``.

Units: the values are SI inside; the summaries print lengths in mm, DH angle changes in mrad
(terminal) or rad (full), compliances in rad/Nm, the residual delay in ms, times in s.
"""

from __future__ import annotations

import math

import numpy as np

from .result import CalibrationResult

TERMINAL_SUMMARY_LINES = 11
"""Lines of :func:`terminal_summary_lines` at most; ``powerball calibrate`` adds the line naming
the files it wrote, a dozen in all."""


def terms_line(result: CalibrationResult) -> str | None:
    """The terms estimated beyond the geometry and why: the explicit request, or the auto
    choice with its test, p-values and groups.

    Args:
        result: a calibration result.

    Returns:
        ``terms estimated beyond the geometry: ...``, or None without a model selection.
    """
    selection = result.model_selection
    if selection is None:
        return None
    estimated = ", ".join(selection.estimated) or "none"
    why = []
    if selection.explicit:
        why.append("asked for: " + ", ".join(selection.explicit))
    if selection.mode == "auto":
        tested: list[str] = []
        for family in [c.name.rsplit(" + ", 1)[-1] for c in selection.candidates
                       if c.p_value is not None and not c.name.startswith("pruning")]:
            scores = [c for c in selection.candidates if c.name.endswith(f" + {family}")]
            verdict = "kept" if family in selection.chosen else "not kept"
            entry = f"{family} {verdict} (p = {scores[-1].p_value:.2g})"
            if entry not in tested:
                tested.append(entry)
        why.append(
            f"auto: {', '.join(tested)}; signed-rank test over {selection.groups} "
            f"{selection.group_kind}, alpha {selection.alpha:g}, smallest reachable p "
            f"{selection.smallest_reachable_p:.2g}"
        )
    elif selection.mode == "skipped":
        why.append("the model selection was skipped (see notes)")
    return f"terms estimated beyond the geometry: {estimated}" + (
        f" ({'; '.join(why)})" if why else "")


def repeatability_line(result: CalibrationResult) -> str | None:
    """The measured repeatability (mm per axis), or None when no pose was read repeatedly.

    Args:
        result: a calibration result.

    Returns:
        ``repeatability: ...`` or None.
    """
    spread = result.repeatability
    if spread is None or spread.sigma_m is None:
        return None
    return (f"repeatability: {spread.sigma_m * 1e3:.4f} mm per axis from "
            f"{spread.repeated_poses} repeatedly read poses ({spread.readings} readings "
            f"of {spread.poses} poses)")


def held_out_line(result: CalibrationResult, nominal: bool = False) -> str | None:
    """The chosen and the geometric model on the same held-out samples (mm).

    Args:
        result: a calibration result.
        nominal: also give the nominal model's held-out RMS.

    Returns:
        ``held-out (...): geometric model RMS ..., chosen model RMS ...``, or None without
        held-out samples.
    """
    if result.holdout_geometric is None or not result.holdout_samples:
        return None
    line = (
        f"held-out ({result.holdout_samples} samples, {result.holdout_after.count} points, "
        f"the same for both): geometric model RMS {result.holdout_geometric.rms * 1e3:.3f} "
        f"mm (max {result.holdout_geometric.maximum * 1e3:.3f}), chosen model RMS "
        f"{result.holdout_after.rms * 1e3:.3f} mm "
        f"(max {result.holdout_after.maximum * 1e3:.3f})"
    )
    return line + (f"; nominal {result.holdout_before.rms * 1e3:.3f} mm" if nominal else "")


def selection_lines(result: CalibrationResult) -> list[str]:
    """What was estimated beyond the geometry and why, and the chosen and geometric models on the
    same held-out samples.

    Args:
        result: a calibration result.

    Returns:
        Lines: the estimated terms with their reason (the auto choice with its test, p-values and
        groups, or the explicit request), the measured repeatability, the held-out comparison.
    """
    lines = (terms_line(result), repeatability_line(result), held_out_line(result))
    return [line for line in lines if line is not None]


def _fixed_text(result: CalibrationResult) -> str:
    """The DH, camera and marker values fixed at nominal, by name; beta / compliance entries
    that do not apply or were not kept are counted (named in the report)."""
    reasons = result.identifiability.fixed_reasons
    physics = [name for name in reasons if name.startswith(("beta_", "compliance_"))]
    fixed = ", ".join(name for name in reasons if name not in physics)
    if physics:
        fixed += f" (and {len(physics)} beta/compliance entries, reasons in report.json)"
    return fixed


def _samples_text(result: CalibrationResult) -> str:
    return (f"samples: {result.observations.sample_count} "
            f"({result.observations.measurement_count} marker positions, {result.outliers} "
            f"outliers), start from {result.start_method.replace('_', ' ')}")


def _fit_text(result: CalibrationResult) -> str:
    iterations = result.solver.iterations
    return (f"condition number {result.condition_number:.1f}, O1 "
            f"{result.observability_index:.3g}, {iterations} "
            f"iteration{'' if iterations == 1 else 's'}, {result.time_s:.2f} s")


def _term_values(result: CalibrationResult) -> list[str]:
    """Each estimated compliance, beta and harmonic pair with its standard deviation."""
    values = []
    for j in np.flatnonzero(np.isfinite(result.compliance_std)):
        c, c_std = result.compliance[j], result.compliance_std[j]
        stiffness = f", stiffness {1 / c:.4g} Nm/rad" if c > 0 else ""
        values.append(f"joint {j + 1} compliance {c:.4g} +- {c_std:.2g} rad/Nm{stiffness}"
                      + (" (effective: lumped masses)" if result.effective_compliance else ""))
    for b in np.flatnonzero(np.isfinite(result.beta_std)):
        values.append(f"beta_{b + 1} {result.beta[b]:+.4g} +- {result.beta_std[b]:.2g} rad "
                      "(Hayati, parallel axes)")
    for j in np.flatnonzero(np.isfinite(result.harmonics_std).any(axis=1)):
        (s, c), (s_std, c_std) = result.harmonics[j] * 1e3, result.harmonics_std[j] * 1e3
        values.append(f"joint {j + 1} harmonic error {s:+.4g} sin q + {c:+.4g} cos q mrad "
                      f"(+- {s_std:.2g}, {c_std:.2g} mrad; amplitude {np.hypot(s, c):.3g} mrad)")
    return values


def _delay_line(result: CalibrationResult) -> str:
    residual_s, residual_std_s = result.delay_residual_s, result.delay_residual_std_s
    if residual_s is not None and residual_std_s is not None:  # the delay was estimated
        return (
            f"residual delay: {residual_s * 1e3:+.3f} ms +- "
            f"{residual_std_s * 1e3:.2g} ms "  # 2 significant digits: sub-microsecond at 1M samples
            f"(velocities from {result.velocity_source}, {result.samples_with_velocity} samples)"
        )
    return f"residual delay: not estimated ({result.delay_fixed_reason})"


def summary_lines(result: CalibrationResult) -> list[str]:
    """The full human summary (``calibrate.log``, ``powerball demo``).

    Args:
        result: a calibration result.

    Returns:
        Lines without newlines: samples, free and fixed parameters, RMS before/after, held-out
        errors, model selection, residual delay, the change of every DH value (mm, rad) with its
        standard deviation, and the warnings.
    """
    lines = [
        _samples_text(result),
        f"free parameters: {int(result.space.free.sum())}; fixed at nominal: "
        f"{_fixed_text(result)}",
        f"RMS error: {result.errors_before.rms * 1e3:.3f} mm nominal -> "
        f"{result.errors_after.rms * 1e3:.3f} mm "
        + (
            f"calibrated; held-out {result.holdout_before.rms * 1e3:.3f} -> "
            f"{result.holdout_after.rms * 1e3:.3f} mm "
            f"(max {result.holdout_after.maximum * 1e3:.3f} mm)"
            if result.holdout_samples
            else "calibrated; no held-out samples (holdout fraction 0)"
        ),
        _fit_text(result),
    ]
    lines += selection_lines(result)
    lines += [f"  {value}" for value in _term_values(result)]
    lines.append(_delay_line(result))
    table, nominal = result.state.dh_table, result.nominal.dh_table()
    std = result.std[:24].reshape(6, 4)
    for i in range(6):
        cells = []
        for c, label in enumerate(("theta", "d", "a", "alpha")):
            scale, unit = (1.0, "rad") if c in (0, 3) else (1e3, "mm")
            delta = (table[i, c] - nominal[i, c]) * scale
            spread = "fixed" if math.isnan(std[i, c]) else f"+-{std[i, c] * scale:.2g}"
            cells.append(f"{label} {delta:+.4g} {unit} ({spread})")
        lines.append(f"  joint {i + 1} change: " + ", ".join(cells))
    lines += [f"warning: {w}" for w in result.warnings]
    return lines


def dh_change_lines(result: CalibrationResult) -> list[str]:
    """The change from nominal of every free DH value, by parameter name: lengths in mm on one
    line, angles in mrad on another (the fixed ones are named on the free-parameters line).

    Args:
        result: a calibration result.

    Returns:
        Up to two lines, ``DH length changes (mm): a_1 -1.848, ...`` and
        ``DH angle changes (mrad): ...``.
    """
    change = (result.state.dh_table - result.nominal.dh_table()).reshape(-1)
    free = result.space.free[:24]
    lengths, angles = [], []
    for i in np.flatnonzero(free):
        name = result.space.names[i]
        if i % 4 in (1, 2):
            lengths.append(f"{name} {change[i] * 1e3:+.3f}")
        else:
            angles.append(f"{name} {change[i] * 1e3:+.3f}")
    lines = []
    if lengths:
        lines.append("DH length changes (mm): " + ", ".join(lengths))
    if angles:
        lines.append("DH angle changes (mrad): " + ", ".join(angles))
    return lines


def terminal_summary_lines(result: CalibrationResult, log_name: str = "calibrate.log") -> list[str]:
    """What ``powerball calibrate`` prints (issue 30): at most :data:`TERMINAL_SUMMARY_LINES`
    lines however many terms and warnings there are.

    Args:
        result: a calibration result.
        log_name: the log file the warnings beyond the first are referred to.

    Returns:
        Lines: samples and fit; free and fixed parameters; the RMS error before and after; the
        held-out errors of the geometric and the chosen model (and the nominal one); the terms
        estimated and why; their values on one line; the repeatability; the residual delay; the
        DH changes (lengths, angles); the first warning and the count of the others.
    """
    lines = [
        f"{_samples_text(result)}; {_fit_text(result)}",
        f"free parameters: {int(result.space.free.sum())}; fixed at nominal: "
        f"{_fixed_text(result)}",
        f"RMS error: {result.errors_before.rms * 1e3:.3f} mm nominal -> "
        f"{result.errors_after.rms * 1e3:.3f} mm calibrated (all samples)",
        held_out_line(result, nominal=True)
        or "held-out: no held-out samples (holdout fraction 0)",
    ]
    values = "; ".join(_term_values(result))
    optional = [terms_line(result), f"  {values}" if values else None, repeatability_line(result)]
    lines += [line for line in optional if line is not None]
    lines.append(_delay_line(result))
    lines += dh_change_lines(result)
    if result.warnings:
        more = len(result.warnings) - 1
        lines.append(f"warning: {result.warnings[0]}"
                     + (f" (and {more} more warning{'s' * (more > 1)} in {log_name} and "
                        "report.json)" if more else ""))
    return lines
