"""Screenshots of HTML files in headless Chromium (software WebGL through SwiftShader).

``require_chromium()`` skips the calling test when no Chromium is installed,
but fails it when the environment variable ``CI`` is set (CI installs
Debian's ``chromium``). Pages are opened from ``file://``; Chromium runs with
background networking off and a throw-away profile.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

CANDIDATES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def chromium_path() -> str | None:
    for name in CANDIDATES:
        path = shutil.which(name)
        if path:
            return path
    return None


def require_chromium() -> str:
    path = chromium_path()
    if path is None:
        message = f"no headless Chromium found (looked for {', '.join(CANDIDATES)})"
        if os.environ.get("CI"):
            pytest.fail(message + "; CI must install Debian's chromium (see .ci/run)")
        pytest.skip(message)
    return path


def screenshot(html: str | Path, png: str | Path, size: tuple[int, int] = (1280, 800),
               virtual_time_ms: int = 5000, timeout_s: float = 120.0) -> np.ndarray:
    """Render ``html`` and write ``png``; returns the image as an (H, W, 3) uint8 array."""
    from PIL import Image

    browser = require_chromium()
    html, png = Path(html).resolve(), Path(png).resolve()
    png.unlink(missing_ok=True)
    with tempfile.TemporaryDirectory(prefix="chromium-profile-") as profile:
        command = [
            browser,
            "--headless=new",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--no-sandbox",
            "--disable-gpu-sandbox",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
            f"--user-data-dir={profile}",
            f"--screenshot={png}",
            f"--window-size={size[0]},{size[1]}",
            f"--virtual-time-budget={virtual_time_ms}",
            html.as_uri(),
        ]
        completed = subprocess.run(
            command, capture_output=True, text=True, timeout=timeout_s, check=False
        )
    if not png.exists():
        raise AssertionError(
            f"Chromium wrote no screenshot (exit {completed.returncode}): "
            f"{completed.stderr[-2000:]}"
        )
    with Image.open(png) as image:
        return np.asarray(image.convert("RGB"))


def pixels_near(image: np.ndarray, rgb: tuple[float, float, float], tolerance: float = 40.0) -> int:
    """Number of pixels within ``tolerance`` (0-255 units, Euclidean) of the colour ``rgb`` in [0,
    1]."""
    target = np.asarray(rgb, dtype=float) * 255.0
    return int(np.sum(np.linalg.norm(image.astype(float) - target, axis=2) < tolerance))


def pixels_of_hue(image: np.ndarray, rgb: tuple[float, float, float], min_cosine: float = 0.995,
                  min_saturation: float = 0.25) -> int:
    """Pixels whose colour points the same way as ``rgb`` (any brightness: lit surfaces), and
    saturated."""
    pixels = image.reshape(-1, 3).astype(float)
    norms = np.linalg.norm(pixels, axis=1)
    target = np.asarray(rgb, dtype=float)
    cosine = pixels @ (target / np.linalg.norm(target)) / np.maximum(norms, 1e-9)
    saturation = (pixels.max(axis=1) - pixels.min(axis=1)) / np.maximum(pixels.max(axis=1), 1e-9)
    return int(np.sum((cosine > min_cosine) & (saturation > min_saturation) & (norms > 40)))
