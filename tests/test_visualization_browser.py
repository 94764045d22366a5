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
from powerball_pin.visualization.calibration_legend import AXIS_RGB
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


IK_ARGUMENTS = ["view", "ik", "--xyz", "0.45", "0.15", "0.55", "--quat", "0", "1", "0", "0",
                "--previous", "0.3", "0.2", "1.3", "0", "1.2", "0.3"]


def _text_line_heights(image: np.ndarray, box: tuple[int, int, int, int]) -> list[int]:
    """Heights (px) of the text lines inside a label card: runs of rows holding dark, unsaturated
    pixels."""
    x0, x1, y0, y1 = box
    crop = image[y0:y1 + 1, x0:x1 + 1].astype(float)
    high, low = crop.max(axis=2), crop.min(axis=2)
    rows = ((high < 170) & (high - low < 40)).any(axis=1)
    heights, start = [], None
    for y, inked in enumerate(np.r_[rows, False]):
        if inked and start is None:
            start = y
        elif not inked and start is not None:
            heights.append(y - start)
            start = None
    return heights


def test_ik_page_shows_the_solution_arms_readable_labels_and_every_target(tmp_path, capsys):
    from scipy import ndimage

    from powerball_pin.ik import solve_ik
    from powerball_pin.model.model_file import default_model
    from powerball_pin.model.transforms import transform_from_xyz_quaternion
    from powerball_pin.visualization.ik_view import TRIAD_COLORS, draw_ik_solutions
    from powerball_pin.visualization.static_html import RecordingWindow

    require_chromium()
    page = tmp_path / "ik.html"
    assert main([*IK_ARGUMENTS, "--html", str(page)]) == 0
    states = dict(line.split(": ")[:2] for line in capsys.readouterr().out.splitlines()[:8])
    assert page.stat().st_size <= 5e6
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
    # label cards (opaque white): eight solutions and the legend, every text line at least 12 px
    # tall
    labels, _ = ndimage.label(np.all(image >= 254, axis=2))
    sizes = np.bincount(labels.ravel())
    cards = [_box(labels == k) for k in np.flatnonzero(sizes > 3000) if k != 0]
    assert len(cards) == 9, f"expected 8 label cards and the legend, found {len(cards)}"
    for card in cards:
        heights = _text_line_heights(image, card)
        assert len(heights) >= 2 and min(heights) >= 12, f"label at {card}: text lines {heights} px"
    # the target triad is visible at every arm: its red x axis next to each cell's target on screen
    target = transform_from_xyz_quaternion(
        np.array([0.45, 0.15, 0.55]), np.array([0.0, 1.0, 0.0, 0.0])
    )
    model = default_model()
    result = solve_ik(model, target, previous=np.array([0.3, 0.2, 1.3, 0, 1.2, 0.3]))
    scene = draw_ik_solutions(RecordingWindow().visualizer(), model, result, target)
    red = np.array([(TRIAD_COLORS["x"] >> s) & 0xFF for s in (16, 8, 0)], dtype=float)
    for code, cell in scene.cells.items():
        x, y = (
            scene.camera.pixels((cell.transform_world_to_scene @ target)[None, :3, 3])[0]
            .round()
            .astype(int)
        )
        window = image[max(0, y - 40) : y + 41, max(0, x - 40) : x + 41].astype(float)
        assert np.sum(np.linalg.norm(window - red, axis=2) < 50) > 30, (
            f"target triad of {code} not visible"
        )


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
    """Pixels of drawn content: saturated colours or dark shades (not the grey floor or the light
    background), without Meshcat's "Open Controls" button (top right)."""
    pixels = image.astype(float)
    high, low = pixels.max(axis=2), pixels.min(axis=2)
    mask = (((high - low) / np.maximum(high, 1) > 0.25) & (high > 40)) | (high < 90)
    mask[:24, 1000:] = False
    return mask


def test_demo_calibration_page_shows_both_errors_apart_and_the_legend_beside_the_data(
    tmp_path, capsys
):
    require_chromium()
    assert main(["demo", "-o", str(tmp_path / "demo")]) == 0
    calibrate_rms = re.search(
        r"RMS error: ([0-9.]+) mm nominal -> ([0-9.]+) mm", capsys.readouterr().out
    ).groups()
    page, bare = tmp_path / "calibration.html", tmp_path / "bare.html"
    directory = str(tmp_path / "demo" / "calibration")
    assert main(["view", "calibration", directory, "--html", str(page)]) == 0
    out = capsys.readouterr().out
    assert (
        re.search(r"RMS error: ([0-9.]+) mm nominal -> ([0-9.]+) mm", out).groups() == calibrate_rms
    )
    assert main(["view", "calibration", directory, "--hide", "legend", "--html", str(bare)]) == 0
    image = screenshot(page, tmp_path / "calibration.png")
    _keep(tmp_path / "calibration.png", "view_calibration.png")
    legend = _largest_white_card(image)
    lx0, lx1, ly0, ly1 = legend
    assert (lx1 - lx0) > 250 and (ly1 - ly0) > 200, f"legend card too small: {legend}"
    outside = np.ones(image.shape[:2], dtype=bool)
    outside[ly0 : ly1 + 1, lx0 : lx1 + 1] = False  # the legend's own colour swatches do not count
    calibrated = (
        np.linalg.norm(image.astype(float) - np.array(CALIBRATED_RGB) * 255, axis=2) < 40
    ) & outside
    nominal = (
        np.linalg.norm(image.astype(float) - np.array(NOMINAL_RGB) * 255, axis=2) < 40
    ) & outside
    assert calibrated.sum() > 300, f"calibrated-error colour: {calibrated.sum()} pixels"
    assert nominal.sum() > 300, f"nominal-error colour: {nominal.sum()} pixels"
    assert not (calibrated & nominal).any()  # the two colour classes never meet: distinguishable
    assert np.linalg.norm(np.subtract(CALIBRATED_RGB, NOMINAL_RGB)) * 255 > 200
    assert pixels_of_hue(image, (0.93, 0.55, 0.14)) > 100, (
        "the arm (orange links of the URDF) not drawn"
    )
    # the same scene without the legend: everything drawn lies outside the legend's box
    data = _box(_content(screenshot(bare, tmp_path / "bare.png")))
    dx0, dx1, dy0, dy1 = data
    assert lx1 < dx0 or dx1 < lx0 or ly1 < dy0 or dy1 < ly0, (
        f"legend {legend} intersects the data {data}"
    )
    # --magnify 200 --error-min 0.5 stays readable: the capped, thinned vectors cover under 3 % of
    # the screen (the uncapped 3000 covered 4.8 % and hid the J4 label) and the axis labels show
    loud = tmp_path / "loud.html"
    assert main(["view", "calibration", directory, "--magnify", "200", "--error-min", "0.5",
                 "--html", str(loud)]) == 0
    assert "capped at" in capsys.readouterr().out
    loud_image = screenshot(loud, tmp_path / "loud.png")
    _keep(tmp_path / "loud.png", "view_calibration_magnified.png")
    red = np.linalg.norm(loud_image.astype(float) - np.array(NOMINAL_RGB) * 255, axis=2) < 40
    red[:, : _largest_white_card(loud_image)[1] + 1] = False  # not the legend's swatch
    assert red.mean() < 0.03, f"error vectors cover {red.mean():.1%} of the screen"
    assert pixels_near(loud_image, AXIS_RGB, 40) > 1000  # the purple CPA axes and their labels
