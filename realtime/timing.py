"""Timing between keyframes: velocities (paper Eq. 3) and durations back from them (Eq. 6).

Eq. 3, per channel: v_{i+1} = (k_{i+1} - k_i) / dt_i, for i = 0..k-2. Row 0 has no preceding keyframe; it
is stored as zeros so the velocity block keeps one row per keyframe (it carries no information and is
ignored on the way back).

Eq. 6 per channel would give one duration per channel, and after a generator they disagree. One duration
per interval comes instead from least squares over all channels c:

    dt_i = argmin_dt sum_c (dk_c - v_c dt)^2 = sum_c v_c dk_c / sum_c v_c^2

which weights each channel by its speed, so channels that barely move (v near zero, where dk / v is noise
over noise) have almost no say. Guards: channels with |v| under ``rel_floor`` x the interval's largest |v|
are dropped; an interval whose velocities are all (near) zero, or whose estimate is not positive (velocity
pointing against the displacement), has no duration of its own and takes ``fallback_s`` (default: the
median of the intervals that do have one; failing that, ``default_s``). Results are at least
``min_duration_s`` and, when given, at most ``max_duration_s`` (velocities a generator left near zero while
the pose still moves would otherwise stretch one interval without bound).
"""

from __future__ import annotations

import numpy as np

from glove_io.errors import BadInput


def keyframe_velocities(key_values: np.ndarray, key_times: np.ndarray) -> np.ndarray:
    """Eq. 3: (k, C) key values and (k,) strictly increasing times -> (k, C) velocities, row 0 zero."""
    kv = np.asarray(key_values, dtype=np.float64)
    kt = np.asarray(key_times, dtype=np.float64)
    if kt.shape != kv.shape[:1]:
        raise ValueError(f"key_times must be ({len(kv)},), got {kt.shape}")
    dt = np.diff(kt)
    if np.any(dt <= 0):
        raise BadInput("keyframe times must be strictly increasing")
    v = np.zeros_like(kv)
    v[1:] = np.diff(kv, axis=0) / dt.reshape((-1,) + (1,) * (kv.ndim - 1))
    return v


def durations_from_velocities(
    key_values: np.ndarray,
    velocities: np.ndarray,
    fallback_s: float | None = None,
    default_s: float = 0.1,
    min_duration_s: float = 1e-3,
    rel_floor: float = 1e-3,
    max_duration_s: float | None = None,
) -> np.ndarray:
    """Eq. 6 as least squares over channels: (k, C) keys and (k, C) velocities -> (k-1,) durations, s."""
    kv = np.asarray(key_values, dtype=np.float64).reshape(len(key_values), -1)
    v = np.asarray(velocities, dtype=np.float64).reshape(len(velocities), -1)[1:]
    if v.shape != (len(kv) - 1, kv.shape[1]):
        raise ValueError(f"velocities must match the keys' shape {kv.shape}")
    dk = np.diff(kv, axis=0)
    peak = np.abs(v).max(axis=1, keepdims=True)
    v = np.where(np.abs(v) >= rel_floor * peak, v, 0.0)  # drop near-zero channels
    vv = np.einsum("ij,ij->i", v, v)
    vd = np.einsum("ij,ij->i", v, dk)
    with np.errstate(divide="ignore", invalid="ignore"):
        dt = vd / vv
    ok = (peak[:, 0] > 0) & np.isfinite(dt) & (dt > 0)
    if fallback_s is None:
        fallback_s = float(np.median(dt[ok])) if np.any(ok) else default_s
    dt = np.maximum(np.where(ok, dt, fallback_s), min_duration_s)
    return dt if max_duration_s is None else np.minimum(dt, max_duration_s)


def times_from_durations(durations: np.ndarray, start_time: float = 0.0) -> np.ndarray:
    """(k-1,) durations -> (k,) keyframe times starting at ``start_time``."""
    return start_time + np.concatenate([[0.0], np.cumsum(durations)])
