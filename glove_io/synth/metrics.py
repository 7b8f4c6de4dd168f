"""Measures of Table 1's qualities on any hand motion: range of motion, duration ratio, finger
asynchrony and motion energy. The corpus tests use them; so can an evaluation of transferred motion.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d, uniform_filter1d

from glove_io.motion import HandMotion
from glove_io.skeleton import JOINT_INDEX
from glove_io.synth.hand import ACTIVE_CHANNELS, LONG_FINGERS, X

_ACTIVE_J = np.array([c[0] for c in ACTIVE_CHANNELS])
_ACTIVE_A = np.array([c[1] for c in ACTIVE_CHANNELS])

#: Joints summed into each finger's flexion curve for the asynchrony measure.
FINGER_FLEXION_JOINTS: dict[str, tuple[int, ...]] = {
    "thumb": (JOINT_INDEX["thumb_metacarpal"], JOINT_INDEX["thumb_proximal"], JOINT_INDEX["thumb_distal"]),
    **{f: (JOINT_INDEX[f"{f}_proximal"], JOINT_INDEX[f"{f}_intermediate"]) for f in LONG_FINGERS},
}


def range_of_motion(motion: HandMotion) -> float:
    """Sum over the active channels (finger, thumb, wrist) of the 5-95 percentile span, degrees.
    Percentiles, not min/max, so glove noise and tremor barely count."""
    values = motion.angles[:, _ACTIVE_J, _ACTIVE_A]
    lo, hi = np.percentile(values, [5.0, 95.0], axis=0)
    return float((hi - lo).sum())


def finger_curves(motion: HandMotion, samples: int = 200, smooth_s: float = 0.04) -> np.ndarray:
    """Each finger's flexion (thumb first) resampled to ``samples`` points of normalised time, (5, S).
    A Gaussian low-pass (sigma ``smooth_s``) first takes out glove noise and 8-12 Hz tremor, which
    are not the finger's movement."""
    u = np.linspace(0.0, 1.0, len(motion))
    grid = np.linspace(0.0, 1.0, samples)
    sigma = max(smooth_s * motion.rate, 1e-3)
    curves = [gaussian_filter1d(motion.angles[:, list(j), X].sum(axis=1), sigma, mode="nearest")
              for j in FINGER_FLEXION_JOINTS.values()]
    return np.stack([np.interp(grid, u, c) for c in curves])


def finger_lags(reference: HandMotion, other: HandMotion, max_lag: float = 0.2, samples: int = 200,
                min_span_deg: float = 5.0, min_correlation: float = 0.5) -> np.ndarray:
    """Per finger (thumb first), the lag of ``other`` behind ``reference`` as a fraction of the
    gesture: the shift that best aligns their flexion *velocity* curves on normalised time
    (velocity, so that slow posture changes such as a sad droop do not pull the alignment).
    NaN where the lag is undefined: the finger barely moves in ``reference`` (< ``min_span_deg``)
    or no shift makes the curves alike (peak normalised correlation < ``min_correlation``)."""
    a, b = finger_curves(reference, samples), finger_curves(other, samples)
    moving = np.ptp(a, axis=1) >= min_span_deg
    a, b = np.gradient(a, axis=1), np.gradient(b, axis=1)
    a = a - a.mean(axis=1, keepdims=True)
    b = b - b.mean(axis=1, keepdims=True)
    k = int(max_lag * samples)
    shifts = np.arange(-k, k + 1)
    scores = np.empty((len(a), len(shifts)))
    for i, s in enumerate(shifts):  # a small (2k+1) loop; each step vectorised over fingers
        x, y = (a[:, : samples - s], b[:, s:]) if s >= 0 else (a[:, -s:], b[:, : samples + s])
        norm = np.sqrt((x * x).sum(axis=1) * (y * y).sum(axis=1))
        scores[:, i] = (x * y).sum(axis=1) / np.where(norm > 0, norm, np.inf)
    best = scores.argmax(axis=1)
    lags = shifts[best] / samples
    defined = moving & (scores[np.arange(len(a)), best] >= min_correlation)
    return np.where(defined, lags, np.nan)


def finger_asynchrony(reference: HandMotion, other: HandMotion) -> float:
    """Spread (std) across the fingers of their lags against a ground-truth partner: 0 when
    ``other`` is ``reference`` re-timed as a whole, larger when fingers drift apart in phase.
    Fingers whose lag is undefined (see :func:`finger_lags`) are left out; 0 if fewer than two remain."""
    lags = finger_lags(reference, other)
    lags = lags[~np.isnan(lags)]
    return float(np.std(lags)) if len(lags) >= 2 else 0.0


def motion_energy(motion: HandMotion, window_s: float = 0.1) -> np.ndarray:
    """Per frame, the joint angular speed: root mean square over the 81 channels of each channel's
    speed, deg/s, after a ``window_s`` moving average (which takes out most of the glove's white
    noise). The same quantity as the segmenter's motion energy (``realtime.segmenter``). Shape (N,)."""
    size = max(1, int(round(window_s * motion.rate)))
    smooth = uniform_filter1d(motion.flat, size, axis=0, mode="nearest")
    speed = np.gradient(smooth, motion.times, axis=0)
    return np.sqrt((speed * speed).mean(axis=1))
