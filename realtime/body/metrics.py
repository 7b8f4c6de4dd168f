"""Body motion measures: mean joint speed (the paper's §4.2.3 cue) and emotion-classifier features.

Speeds are in file units per second (cm/s for the Bandai data) on world positions, so the root's travel
counts: a brisk walk is faster than a slow one even where the limbs swing alike.
"""

from __future__ import annotations

import numpy as np

from realtime.body.clips import window_starts

FEATURE_WINDOW = 30
FEATURE_STRIDE = 10


def mean_joint_speed(positions: np.ndarray, frame_time: float) -> float:
    """Mean over frames and joints of |dp/dt| for positions (F, J, 3)."""
    if len(positions) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(positions, axis=0), axis=-1).mean() / frame_time)


def window_features(positions: np.ndarray, frame_time: float) -> np.ndarray:
    """Emotion cues of one window of body-joint positions (L, J, 3); joint 0 is the hips.

    Per joint: log mean speed (world), log mean speed relative to the hips, log mean acceleration
    relative to the hips, spread of the pose relative to the hips (range of motion), mean height relative
    to the hips (posture: a sad body droops); plus the hips' log ground speed.
    """
    p = np.asarray(positions, dtype=np.float64)
    rel = p - p[:, :1]
    v = np.diff(p, axis=0) / frame_time
    vr = np.diff(rel, axis=0) / frame_time
    ar = np.diff(vr, axis=0) / frame_time if len(vr) > 1 else np.zeros_like(vr)
    speed = np.log1p(np.linalg.norm(v, axis=-1).mean(axis=0))
    speed_rel = np.log1p(np.linalg.norm(vr[:, 1:], axis=-1).mean(axis=0))
    accel_rel = np.log1p(np.linalg.norm(ar[:, 1:], axis=-1).mean(axis=0))
    spread = np.log1p(rel[:, 1:].std(axis=0).sum(axis=-1))
    height = rel[:, 1:, 1].mean(axis=0)
    ground = np.log1p(np.linalg.norm(v[:, 0, [0, 2]], axis=-1).mean())
    return np.concatenate([speed, speed_rel, accel_rel, spread, height, [ground]])


def clip_features(positions: np.ndarray, frame_time: float, length: int = FEATURE_WINDOW,
                  stride: int = FEATURE_STRIDE) -> np.ndarray:
    """:func:`window_features` of every window of a clip (n_windows, D)."""
    return np.stack([window_features(positions[a:b], frame_time)
                     for a, b in window_starts(len(positions), length, stride)])
