"""The static pages of both views rendered in real headless Chromium (software WebGL).

Set ``POWERBALL_UPDATE_SCREENSHOTS=1`` to copy the screenshots to ``docs/images/`` for the README.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
from browser import pixels_near, pixels_of_hue, require_chromium, screenshot
from test_visualization_calibration import simulated

from powerball_pin.cli import main
from powerball_pin.visualization.calibration_files import save_calibration_view_data
from powerball_pin.visualization.calibration_view import CALIBRATED_RGB, MEASURED_RGB, NOMINAL_RGB
from powerball_pin.visualization.ik_view import NEAREST_RGB, SOLUTION_COLORS

IMAGES = Path(__file__).resolve().parents[1] / "docs" / "images"


def _keep(png: Path, name: str) -> None:
    if os.environ.get("POWERBALL_UPDATE_SCREENSHOTS"):
        IMAGES.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(png, IMAGES / name)


def _background_fraction(image: np.ndarray) -> float:
    _, counts = np.unique(image.reshape(-1, 3) // 8, axis=0, return_counts=True)
    return float(counts.max() / counts.sum())


def test_ik_page_shows_the_solution_arms(tmp_path, capsys):
    require_chromium()
    page = tmp_path / "ik.html"
    assert main(["view", "ik", "--xyz", "0.45", "0.15", "0.55", "--quat", "0", "1", "0", "0",
                 "--previous", "0.3", "0.2", "1.3", "0", "1.2", "0.3", "--html", str(page)]) == 0
    states = dict(line.split(": ")[:2] for line in capsys.readouterr().out.splitlines()[:8])
    image = screenshot(page, tmp_path / "ik.png")
    _keep(tmp_path / "ik.png", "view_ik.png")
    assert image.shape == (800, 1280, 3)
    assert _background_fraction(image) < 0.6  # not a blank canvas
    drawn = [code for code, state in states.items() if state in ("within_limits", "nearest")]
    assert drawn, "the pose must have solutions inside the limits"
    for code in drawn:  # lit arms: the colour's hue at any brightness
        assert pixels_of_hue(image, SOLUTION_COLORS[code]) > 150, f"solution {code} not visible"
    assert "nearest" in states.values()
    assert pixels_near(image, NEAREST_RGB, 60) > 500  # the gold plate under the nearest solution


def test_calibration_page_shows_tracks_and_arm(tmp_path):
    require_chromium()
    data, _ = simulated(samples_per_sweep=80)
    save_calibration_view_data(tmp_path / "calibration", data)
    page = tmp_path / "calibration.html"
    assert main(["view", "calibration", str(tmp_path / "calibration"), "--residual-min", "5",
                 "--html", str(page)]) == 0
    image = screenshot(page, tmp_path / "calibration.png")
    _keep(tmp_path / "calibration.png", "view_calibration.png")
    assert _background_fraction(image) < 0.8
    assert pixels_near(image, NOMINAL_RGB) > 100, "nominal tracks (red lines) not drawn"
    assert pixels_near(image, CALIBRATED_RGB) > 100, "calibrated tracks (blue lines) not drawn"
    assert pixels_near(image, MEASURED_RGB, 30) > 100, "measured points not drawn"
    assert pixels_of_hue(image, (0.93, 0.55, 0.14)) > 100, "the arm (orange links of the URDF) not drawn"
