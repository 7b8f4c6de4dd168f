"""Angles in degrees: unwrapping before any distance or interpolation, and wrapping back for display.

Euler angles jump by 360 degrees where they cross +-180; a distance or a spline across such a jump sees a
huge move that never happened. Every keyframe distance and every spline in ``realtime`` therefore works on
unwrapped angles (continuous in time, the first sample unchanged).
"""

from __future__ import annotations

import numpy as np

FULL_TURN_DEG = 360.0


def unwrap_degrees(angles: np.ndarray, axis: int = 0) -> np.ndarray:
    """``angles`` made continuous along ``axis`` (time): steps over 180 degrees become the short way round.

    The first sample is kept; later ones move by whole turns only, so the rotation each sample names is
    unchanged. Angles that never cross +-180 (every hand motion inside the joint limits) come back as is.
    """
    a = np.array(angles, dtype=np.float64)  # a copy: the caller's array stays as it was
    if a.shape[axis] < 2:
        return a
    step = np.diff(a, axis=axis)
    if np.abs(step).max() <= FULL_TURN_DEG / 2:
        return a  # nothing to unwrap (every hand motion inside the joint limits): skip the cumsum
    turns = np.round(step / FULL_TURN_DEG)
    head = [slice(None)] * a.ndim
    head[axis] = slice(1, None)
    a[tuple(head)] -= FULL_TURN_DEG * np.cumsum(turns, axis=axis)
    return a


def wrap_degrees(angles: np.ndarray) -> np.ndarray:
    """Angles brought into [-180, 180) (the same rotations)."""
    a = np.asarray(angles, dtype=np.float64)
    return (a + 180.0) % FULL_TURN_DEG - 180.0
