"""Smooth curve primitives on normalised gesture time ``u`` in [0, 1] (all vectorised over ``u``).

Every primitive is exactly 0 outside its support and has zero velocity and acceleration at its
edges (minimum-jerk ramps), so a gesture built from them starts and ends at rest without kinks.
"""

from __future__ import annotations

import numpy as np


def min_jerk(s: np.ndarray) -> np.ndarray:
    """The minimum-jerk ramp 10s^3 - 15s^4 + 6s^5 from 0 (s <= 0) to 1 (s >= 1) (Flash & Hogan 1985)."""
    s = np.clip(s, 0.0, 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def ramp(u: np.ndarray, start: float, end: float) -> np.ndarray:
    """0 before ``start``, 1 after ``end``, a minimum-jerk ramp between."""
    return min_jerk((u - start) / (end - start))


def hold(u: np.ndarray, rise: tuple[float, float], fall: tuple[float, float]) -> np.ndarray:
    """Rise over ``rise``, hold at 1, fall back to 0 over ``fall``."""
    return ramp(u, *rise) * (1.0 - ramp(u, *fall))


def bump(u: np.ndarray, centre: float, width: float) -> np.ndarray:
    """A raised-cosine bump of height 1 at ``centre``, zero beyond ``width / 2``."""
    s = np.clip((u - centre) / width, -0.5, 0.5)
    return 0.5 * (1.0 + np.cos(2.0 * np.pi * s))


def cycles(u: np.ndarray, n: float, phase: float = 0.0) -> np.ndarray:
    """A 0..1 oscillation with ``n`` cycles over the gesture, delayed by ``phase`` cycles."""
    return 0.5 - 0.5 * np.cos(2.0 * np.pi * (n * u - phase))


def taps(u: np.ndarray, centres: np.ndarray | list[float], width: float) -> np.ndarray:
    """Sum of bumps (taps) at ``centres``; non-overlapping when the centres are ``width`` apart."""
    c = np.asarray(centres, dtype=np.float64)
    return bump(u[..., None], c, width).sum(axis=-1) if c.size else np.zeros_like(u)


def envelope(u: np.ndarray, edge: float = 0.12) -> np.ndarray:
    """The gesture's activity envelope: up over the first ``edge``, down over the last."""
    return hold(u, (0.0, edge), (1.0 - edge, 1.0))
