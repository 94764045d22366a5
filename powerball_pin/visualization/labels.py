"""Text labels in a Meshcat scene: a PNG rendered with Pillow on a flat plane.

Meshcat draws no text of its own; a texture made here renders the same in any
browser (headless Chromium included) and needs no web font. The plane is
turned to face a given point (the default camera), text reading left to
right with world z up.
"""

from __future__ import annotations

import io
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import VisualizationError

Rgb = tuple[float, float, float]

FONT_PIXELS = 56
PADDING_PIXELS = 14


def _rgb255(rgb: Sequence[float], alpha: float = 1.0) -> tuple[int, int, int, int]:
    return (*(round(255 * min(1.0, max(0.0, float(c)))) for c in rgb[:3]), round(255 * alpha))


def label_png(lines: Sequence[str], text_rgb: Rgb = (0.1, 0.1, 0.12), background_rgb: Rgb = (1.0, 1.0, 1.0),
              border_rgb: Rgb | None = None, background_alpha: float = 0.85) -> tuple[bytes, int, int]:
    """PNG bytes, width and height (pixels) of ``lines`` of text on a rounded, bordered card."""
    from PIL import Image, ImageDraw, ImageFont

    if not lines:
        raise VisualizationError("a label needs at least one line of text")
    font = ImageFont.load_default(size=FONT_PIXELS)
    small = ImageFont.load_default(size=int(FONT_PIXELS * 0.7))
    fonts = [font] + [small] * (len(lines) - 1)
    boxes = [f.getbbox(text or " ") for f, text in zip(fonts, lines, strict=True)]
    line_heights = [int(f.size * 1.2) for f in fonts]
    width = max(b[2] for b in boxes) + 2 * PADDING_PIXELS
    height = sum(line_heights) + 2 * PADDING_PIXELS
    image = Image.new("RGBA", (width, height), (0, 0, 0, 0))
    draw = ImageDraw.Draw(image)
    border = 6 if border_rgb is not None else 0
    draw.rounded_rectangle([0, 0, width - 1, height - 1], radius=18,
                           fill=_rgb255(background_rgb, background_alpha),
                           outline=_rgb255(border_rgb) if border_rgb is not None else None, width=border)
    y = PADDING_PIXELS
    for f, text, step in zip(fonts, lines, line_heights, strict=True):
        text_width = f.getbbox(text or " ")[2]
        draw.text(((width - text_width) / 2, y), text, font=f, fill=_rgb255(text_rgb))
        y += step
    buffer = io.BytesIO()
    image.save(buffer, format="PNG")
    return buffer.getvalue(), width, height


def facing_transform(position: ArrayLike, toward: ArrayLike) -> NDArray[np.float64]:
    """Pose of a plane at ``position`` whose normal (z) points at ``toward``, its x horizontal.

    ``x = normalize(e_z x n)``, ``y = n x x`` (the text's up), so text reads left
    to right seen from ``toward``.
    """
    position = np.asarray(position, dtype=float)
    normal = np.asarray(toward, dtype=float) - position
    normal /= np.linalg.norm(normal)
    x_axis = np.cross([0.0, 0.0, 1.0], normal)
    if np.linalg.norm(x_axis) < 1e-9:  # looking straight down
        x_axis = np.array([1.0, 0.0, 0.0])
    x_axis /= np.linalg.norm(x_axis)
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([x_axis, np.cross(normal, x_axis), normal])
    pose[:3, 3] = position
    return pose


def label_object(lines: Sequence[str], height: float, **style):
    """A Meshcat mesh: the label card on a plane ``height`` metres tall (width from the text)."""
    import meshcat.geometry as mg

    png, width_px, height_px = label_png(lines, **style)

    class _Plane(mg.Geometry):
        def __init__(self, width: float, height: float) -> None:
            super().__init__()
            self.width, self.height = width, height

        def lower(self, object_data):
            return {"uuid": self.uuid, "type": "PlaneGeometry", "width": self.width, "height": self.height,
                    "widthSegments": 1, "heightSegments": 1}

    texture = mg.ImageTexture(mg.PngImage(png))
    material = mg.MeshBasicMaterial(map=texture, transparent=True, side=2)
    return mg.Mesh(_Plane(height * width_px / height_px, height), material)


def add_label(node, lines: Sequence[str], position: ArrayLike, toward: ArrayLike, height: float = 0.1,
              **style) -> None:
    """Draw a label at ``node`` (a ``meshcat.Visualizer`` path), centred at ``position``, facing ``toward``."""
    node.set_object(label_object(lines, height, **style))
    node.set_transform(facing_transform(position, toward))
