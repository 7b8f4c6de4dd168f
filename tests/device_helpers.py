"""Shared by the device tests: read a live device until enough frames arrived or time ran out."""

import time


def read_until(device, count: int, timeout: float = 15.0) -> list:
    """Frames read from ``device`` until ``count`` arrived or ``timeout`` seconds passed (no assertion)."""
    frames = []
    deadline = time.monotonic() + timeout
    while len(frames) < count and time.monotonic() < deadline:
        frames += device.read(0.05)
    return frames
