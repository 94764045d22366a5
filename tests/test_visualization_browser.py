"""The static pages of both views rendered in real headless Chromium (software WebGL).

Set ``POWERBALL_UPDATE_SCREENSHOTS=1`` to copy the screenshots to ``docs/images/`` for the README.
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

import numpy as np
from browser import pixels_near, pixels_of_hue, require_chromium, screenshot

from powerball_pin.cli import main
from powerball_pin.visualization.calibration_view import CALIBRATED_RGB, NOMINAL_RGB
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


def _box(mask: np.ndarray) -> tuple[int, int, int, int]:
    """(x0, x1, y0, y1) pixel bounding box of a boolean image."""
    ys, xs = np.nonzero(mask)
    assert xs.size, "nothing found"
    return int(xs.min()), int(xs.max()), int(ys.min()), int(ys.max())


def _largest_white_card(image: np.ndarray) -> tuple[int, int, int, int]:
    """Bounding box of the largest connected region of pure white pixels: the legend card."""
    from scipy import ndimage

    labels, _ = ndimage.label(np.all(image >= 254, axis=2))
    sizes = np.bincount(labels.ravel())[1:]
    return _box(labels == 1 + int(np.argmax(sizes)))


def _content(image: np.ndarray) -> np.ndarray:
    """Pixels of drawn content: saturated colours or dark shades (not the grey floor or the light background),
    without Meshcat's "Open Controls" button (top right)."""
    pixels = image.astype(float)
    high, low = pixels.max(axis=2), pixels.min(axis=2)
    mask = (((high - low) / np.maximum(high, 1) > 0.25) & (high > 40)) | (high < 90)
    mask[:24, 1000:] = False
    return mask


def test_demo_calibration_page_shows_both_errors_apart_and_the_legend_beside_the_data(tmp_path, capsys):
    require_chromium()
    assert main(["demo", "-o", str(tmp_path / "demo")]) == 0
    calibrate_rms = re.search(r"RMS error: ([0-9.]+) mm nominal -> ([0-9.]+) mm", capsys.readouterr().out).groups()
    page, bare = tmp_path / "calibration.html", tmp_path / "bare.html"
    directory = str(tmp_path / "demo" / "calibration")
    assert main(["view", "calibration", directory, "--html", str(page)]) == 0
    out = capsys.readouterr().out
    assert re.search(r"RMS error: ([0-9.]+) mm nominal -> ([0-9.]+) mm", out).groups() == calibrate_rms
    assert main(["view", "calibration", directory, "--hide", "legend", "--html", str(bare)]) == 0
    image = screenshot(page, tmp_path / "calibration.png")
    _keep(tmp_path / "calibration.png", "view_calibration.png")
    legend = _largest_white_card(image)
    lx0, lx1, ly0, ly1 = legend
    assert (lx1 - lx0) > 250 and (ly1 - ly0) > 200, f"legend card too small: {legend}"
    outside = np.ones(image.shape[:2], dtype=bool)
    outside[ly0:ly1 + 1, lx0:lx1 + 1] = False  # the legend's own colour swatches do not count
    calibrated = (np.linalg.norm(image.astype(float) - np.array(CALIBRATED_RGB) * 255, axis=2) < 40) & outside
    nominal = (np.linalg.norm(image.astype(float) - np.array(NOMINAL_RGB) * 255, axis=2) < 40) & outside
    assert calibrated.sum() > 300, f"calibrated-error colour: {calibrated.sum()} pixels"
    assert nominal.sum() > 300, f"nominal-error colour: {nominal.sum()} pixels"
    assert not (calibrated & nominal).any()  # the two colour classes never meet: distinguishable
    assert np.linalg.norm(np.subtract(CALIBRATED_RGB, NOMINAL_RGB)) * 255 > 200
    assert pixels_of_hue(image, (0.93, 0.55, 0.14)) > 100, "the arm (orange links of the URDF) not drawn"
    # the same scene without the legend: everything drawn lies outside the legend's box
    data = _box(_content(screenshot(bare, tmp_path / "bare.png")))
    dx0, dx1, dy0, dy1 = data
    assert lx1 < dx0 or dx1 < lx0 or ly1 < dy0 or dy1 < ly0, f"legend {legend} intersects the data {data}"
