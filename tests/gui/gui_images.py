"""QImage -> numpy for the GUI tests' pixel checks."""

from __future__ import annotations

import numpy as np
from PySide6.QtGui import QImage

VIEW_BACKGROUND = (20, 22, 28)  # the hand views' and plots' background, RGB


def image_rgb(image: QImage) -> np.ndarray:
    """(height, width, 3) uint8 copy of ``image``."""
    image = image.convertToFormat(QImage.Format.Format_RGB888)
    width, height = image.width(), image.height()
    data = np.frombuffer(image.constBits(), np.uint8, image.sizeInBytes())
    rows = data.reshape(height, image.bytesPerLine())
    return rows[:, : width * 3].reshape(height, width, 3).copy()


def pixels_near(rgb: np.ndarray, colour: tuple[int, int, int], tolerance: int = 40) -> int:
    """How many pixels are within ``tolerance`` (per channel) of ``colour`` (0-255 RGB)."""
    return int((np.abs(rgb.astype(int) - np.array(colour)).max(axis=2) < tolerance).sum())


def rgb255(colour: tuple[float, ...]) -> tuple[int, int, int]:
    return tuple(round(255 * c) for c in colour[:3])


def pixels_shaded(rgb: np.ndarray, colour: tuple[int, int, int], tolerance: float = 0.12,
                  darkest: int = 40) -> int:
    """How many pixels are ``colour`` under some lighting (a solid, shaded surface): the same hue and
    saturation at any brightness above ``darkest``, i.e. the pixel over its brightest channel is within
    ``tolerance`` of the colour over its own."""
    pixels = rgb.astype(float)
    bright = pixels.max(axis=2)
    target = np.array(colour, float) / max(colour)
    close = np.abs(pixels / np.maximum(bright, 1)[..., None] - target).max(axis=2) < tolerance
    return int((close & (bright > darkest)).sum())
