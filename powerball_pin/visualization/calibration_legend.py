"""The calibration view's legend: what is drawn, the errors, and what the calibration changed.

Lines, top to bottom: both RMS errors (the numbers ``powerball calibrate`` prints), the error
vectors (magnification, how many, how many capped), the predicted tracks and the joints that
moved along them (left out for static poses, which have no tracks), the CPA axes, the arm under
gravity, the chosen terms beyond the geometry with their values (joint compliance in rad/Nm and
the stiffness 1 / c, Hayati beta in rad, each with its standard deviation when known), and the
DH values that changed by more than :data:`SIGNIFICANT_SIGMAS` standard deviations, per joint
(lengths in mm, angles in rad, the change in sigmas). A node hidden with ``hidden`` is not
listed. The card is placed left of the data on the screen, never over it (:mod:`.screen`).
"""

from __future__ import annotations

import re
from collections.abc import Collection, Sequence
from typing import Any

import numpy as np

from .calibration_data import CalibrationViewData, ParameterChange
from .calibration_scales import ERROR_SCALE_RGB
from .labels import legend_png, png_card
from .screen import screen_card_pose

NOMINAL_RGB = (0.90, 0.16, 0.10)
"""Nominal fit: its error vectors and predicted track (red)."""
CALIBRATED_RGB = (0.10, 0.45, 0.95)
"""Calibrated model: its error vectors and predicted track (blue)."""
AXIS_RGB = (0.45, 0.15, 0.70)
LEGEND_BORDER_RGB = (0.30, 0.30, 0.35)
DEFLECTED_RGB = (0.95, 0.45, 0.75)
"""The translucent arm deflected under gravity (magnified)."""
LEGEND_REGION = (-0.97, -0.34, -0.95, 0.93)
SIGNIFICANT_SIGMAS = 3.0
"""A DH value is listed as changed when |change| > this many standard deviations."""
PER_LINE = 2
"""Changed values per legend line (a joint with more gets a second line)."""
DH_NAME = re.compile(r"^(theta_offset|d|a|alpha)_(\d+)$")

Entry = tuple[str, "tuple[float, float, float] | None"]


def changed_dh_lines(parameters: Sequence[ParameterChange],
                     threshold: float = SIGNIFICANT_SIGMAS) -> list[str]:
    """``J2: a +0.435 mm (24 sigma), alpha +0.00242 rad (83 sigma)``: per joint, the DH values
    that changed by more than ``threshold`` standard deviations (lengths in mm, angles in rad).

    Args:
        parameters: the calibration's parameter changes.
        threshold: sigmas.

    Returns:
        One line per joint (more for a joint with many), in joint order; none when nothing changed
        significantly.
    """
    by_joint: dict[int, list[str]] = {}
    for p in parameters:
        match = DH_NAME.match(p.name)
        if match is None or not p.sigmas > threshold:
            continue
        value = f"{p.change * 1e3:+.3f} mm" if p.unit == "m" else f"{p.change:+.5f} {p.unit}"
        by_joint.setdefault(int(match[2]), []).append(f"{match[1]} {value} ({p.sigmas:.0f} sigma)")
    lines = []
    for joint in sorted(by_joint):
        items = by_joint[joint]
        for k in range(0, len(items), PER_LINE):
            lines.append(f"  J{joint}: " + ", ".join(items[k:k + PER_LINE]))
    return lines


def chosen_term_lines(data: CalibrationViewData) -> list[str]:
    """The terms beyond the geometry the calibrated model has: compliances (rad/Nm and the
    stiffness 1 / c in Nm/rad) and Hayati betas (rad), with standard deviations when known.

    Args:
        data: the view data (its calibrated model and parameters).

    Returns:
        The lines (``no joint compliance, no Hayati beta`` when there are none).
    """
    std = {p.name: p.std for p in data.parameters}

    def plus_minus(name: str) -> str:
        value = std.get(name, float("nan"))
        return f" +- {value:.2g}" if np.isfinite(value) else ""

    lines = []
    compliances = data.calibrated.compliances()
    for j, c in enumerate(compliances):
        if c:
            stiffness = f" (stiffness {1.0 / c:.4g} Nm/rad)" if c > 0 else ""
            lines.append(f"  J{j + 1} compliance {c:.3g}{plus_minus(f'compliance_{j + 1}')} "
                         f"rad/Nm{stiffness}")
    for j, b in enumerate(data.calibrated.betas()):
        if b:
            lines.append(f"  J{j + 1} Hayati beta {b:+.5f}{plus_minus(f'beta_{j + 1}')} rad")
    if not lines:
        return ["terms beyond the DH geometry: none (no compliance, no beta)"]
    return ["terms beyond the DH geometry:", *lines]


def legend_entries(data: CalibrationViewData, scene: Any, medians: dict[str, float],
                   hidden: Collection[str] = ()) -> list[Entry]:
    """The legend's lines and swatches (see the module docstring).

    Args:
        data: the view data.
        scene: the :class:`~.calibration_view.CalibrationScene` drawn so far.
        medians: median error to each model, m.
        hidden: the nodes hidden from the start (not listed).

    Returns:
        ``(text, rgb or None)`` per line.
    """
    nominal, calibrated = data.rms_error("nominal"), data.rms_error("calibrated")
    vectors = scene.error_vectors
    entries: list[Entry] = [
        (f"error to nominal: RMS {nominal * 1e3:.3f} mm", NOMINAL_RGB),
        ("  (camera, markers fitted with nominal DH)", None),
        (f"error to calibrated: RMS {calibrated * 1e3:.3f} mm", CALIBRATED_RGB),
    ]
    if "errors" not in hidden:
        entries.append((f"error vectors x{scene.magnify:g} (medians "
                        f"{medians['nominal'] * 1e3:.2f}, {medians['calibrated'] * 1e3:.2f} mm)",
                        None))
        capped = sum(scene.capped_vectors.values())
        entries.append((f"  {vectors['nominal']} + {vectors['calibrated']} vectors drawn"
                        + (f", {capped} capped at {scene.vector_cap_m:.2f} m" if capped else ""),
                        None))
    if scene.track_labels and not {"nominal", "calibrated"} <= set(hidden):
        entries.append(("red / blue lines: predicted tracks, labelled by", None))
        entries.append(("  the joint that moved: " + ", ".join(dict.fromkeys(scene.track_labels)),
                        None))
    elif scene.tracks_drawn and not {"nominal", "calibrated"} <= set(hidden):
        entries.append(("red / blue lines: predicted tracks", None))
    if "axes" not in hidden:
        entries.append((f"CPA joint axes {', '.join(str(j) for j in scene.axes)}"
                        if scene.axes else "no CPA axes", AXIS_RGB))
    if (scene.deflection_magnify is not None and scene.max_flange_sag_m is not None
            and "arm" not in hidden and "arm_deflected" not in hidden):
        entries.append((f"arm under gravity x{scene.deflection_magnify:g} (flange sag up to "
                        f"{scene.max_flange_sag_m * 1e3:.2f} mm)", DEFLECTED_RGB))
    entries.extend((line, None) for line in chosen_term_lines(data))
    changed = changed_dh_lines(data.parameters)
    if changed:
        entries.append((f"DH changes beyond {SIGNIFICANT_SIGMAS:g} sigma (calibrated - nominal):",
                        None))
        entries.extend((line, None) for line in changed)
    elif data.parameters:
        entries.append((f"no DH value changed beyond {SIGNIFICANT_SIGMAS:g} sigma", None))
    static = "static poses, " if not scene.tracks_drawn else ""
    entries.append((f"{static}{data.sample_count} samples, {int(data.seen.sum())} positions",
                    None))
    return entries


def draw_legend(node, data: CalibrationViewData, scene: Any, medians: dict[str, float],
                color_by: str, hidden: Collection[str] = ()) -> None:
    """Draw the legend card left of the data (``scene.camera`` framed already); sets
    ``scene.legend_lines`` and ``scene.legend_ndc``.

    Args:
        node: the Meshcat node of the legend.
        data: the view data.
        scene: the scene drawn so far.
        medians: median error to each model, m.
        color_by: the error the measured points are coloured by.
        hidden: the nodes hidden from the start.
    """
    entries = legend_entries(data, scene, medians, hidden)
    colorbar = (ERROR_SCALE_RGB, "0", f"{scene.color_range_m[1] * 1e3:.2f} mm (95 %)",
                f"measured points: |error to {color_by}|")
    png, width_px, height_px = legend_png("Calibration errors", entries, colorbar,
                                          border_rgb=LEGEND_BORDER_RGB)
    scene.legend_lines = [text for text, _ in entries]
    camera = scene.camera
    assert camera is not None  # framed before the legend is placed
    x0, x1, y0, y1 = LEGEND_REGION
    metres_x, metres_y = camera.metres_per_ndc()
    width_ndc = x1 - x0
    height_ndc = width_ndc * metres_x / metres_y * height_px / width_px
    if height_ndc > y1 - y0:
        width_ndc *= (y1 - y0) / height_ndc
        height_ndc = y1 - y0
    centre = (x0 + 0.5 * width_ndc, y1 - 0.5 * height_ndc)
    node.set_object(png_card(png, width_px, height_px, height_ndc * metres_y))
    node.set_transform(screen_card_pose(camera, centre))
    scene.legend_ndc = (x0, x0 + width_ndc, y1 - height_ndc, y1)
