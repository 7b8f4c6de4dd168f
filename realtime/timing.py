"""Timing between keyframes: velocities (paper Eq. 3) and durations back from them (Eq. 6).

Eq. 3, per channel: v_{i+1} = (k_{i+1} - k_i) / dt_i, for i = 0..k-2. Row 0 has no preceding keyframe; it
is stored as zeros so the velocity block keeps one row per keyframe (it carries no information and is
ignored on the way back).

Eq. 6 per channel would give one duration per channel, and after a generator they disagree. One duration
per interval comes instead from least squares over all channels c, with the error on the velocities (the
generated, noisy quantity): v_c = dk_c / dt + noise, so

    1 / dt_i = argmin_r sum_c (v_c - r dk_c)^2 = sum_c dk_c v_c / sum_c dk_c^2,  dt_i = (dk . dk) / (dk . v)

Additive noise on v only adds a zero-mean term to dk . v, so the estimate stays unbiased (to second
order); channels that do not move (dk near zero) have no say whatever their velocity. This is the one
estimator of the hand and the body. The other least squares, with the error on the displacements
(``residual="displacement"``, dt = (v . dk) / (v . v)), is kept for comparison only: noise adds to v . v
and pulls every duration short.

Guards: an interval without displacement, or whose velocities point against it, has no duration of its
own and takes ``fallback_s`` (default: the nominal interval, the median of the intervals that do have
one; failing that, ``default_s``). Every duration is kept within ``clamp`` (0.1 to 10 by default) times
the nominal interval: where noise swamps an interval's small displacement, d . v nears zero and the
ratio has a long tail (velocities a generator left near zero while the pose still moves would otherwise
stretch one interval without bound). On the keyframes of synthetic gestures no true interval is beyond
8.3 medians, so clean input comes back exactly; under noise of 5 % of the peak speed the total comes
back at 1.04x (0.65x with the displacement form). Results are at least ``min_duration_s`` and, when
given, at most ``max_duration_s``. Decoders estimate durations from the keys as generated, before any
clipping of the angles to the joint limits: clipping changes the pose, not the timing.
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


#: Durations are kept within these multiples of the nominal interval (by default the median estimate)
#: where the interval's velocities do not point along its displacement (cos^2 below
#: ``CONSISTENT_COS2``): there noise swamps the displacement, d . v nears zero and d . d / d . v has a
#: long tail. An interval whose velocities agree with its displacement is believed up to
#: ``CONSISTENT_CLAMP``: real gestures have pauses (a flutter, a rest, a flutter again puts intervals
#: 20x the median), and clamping them would re-time a clean gesture.
RELATIVE_CLAMP = (0.1, 10.0)
CONSISTENT_CLAMP = (0.01, 100.0)
CONSISTENT_COS2 = 0.5


def durations_from_velocities(
    key_values: np.ndarray,
    velocities: np.ndarray,
    fallback_s: float | None = None,
    default_s: float = 0.1,
    min_duration_s: float = 1e-3,
    max_duration_s: float | None = None,
    residual: str = "velocity",
    nominal_s: float | None = None,
    clamp: tuple[float, float] | None = RELATIVE_CLAMP,
) -> np.ndarray:
    """Eq. 6 as least squares over channels: (k, C) keys and (k, C) velocities -> (k-1,) durations, s.

    ``nominal_s``: the typical interval (default: the median of the intervals' own estimates, else
    ``default_s``); ``clamp`` bounds every duration to that many nominal intervals (None: no bound).
    """
    kv = np.asarray(key_values, dtype=np.float64).reshape(len(key_values), -1)
    v = np.asarray(velocities, dtype=np.float64).reshape(len(velocities), -1)[1:]
    if v.shape != (len(kv) - 1, kv.shape[1]):
        raise ValueError(f"velocities must match the keys' shape {kv.shape}")
    dk = np.diff(kv, axis=0)
    dd = np.einsum("ij,ij->i", dk, dk)
    dv = np.einsum("ij,ij->i", dk, v)
    if residual == "velocity":
        num, den = dd, dv
    elif residual == "displacement":
        num, den = dv, np.einsum("ij,ij->i", v, v)
    else:
        raise ValueError(f"residual must be 'velocity' or 'displacement', got {residual!r}")
    ok = (dd > 1e-12) & (dv > 1e-9 * dd)  # it moves, and the velocities point the way it moves
    dt = num / np.where(ok, den, 1.0)
    if nominal_s is None:
        nominal_s = float(np.median(dt[ok])) if np.any(ok) else default_s
    dt = np.where(ok, dt, nominal_s if fallback_s is None else fallback_s)
    if clamp is not None:
        vv = np.einsum("ij,ij->i", v, v)
        cos2 = dv * dv / np.maximum(dd * vv, 1e-300)  # 1 when the velocities point the way it moves
        consistent = ok & (cos2 >= CONSISTENT_COS2)
        lo = np.where(consistent, min(clamp[0], CONSISTENT_CLAMP[0]), clamp[0])
        hi = np.where(consistent, max(clamp[1], CONSISTENT_CLAMP[1]), clamp[1])
        dt = np.clip(dt, lo * nominal_s, hi * nominal_s)
    dt = np.maximum(dt, min_duration_s)
    return dt if max_duration_s is None else np.minimum(dt, max_duration_s)


def times_from_durations(durations: np.ndarray, start_time: float = 0.0) -> np.ndarray:
    """(k-1,) durations -> (k,) keyframe times starting at ``start_time``."""
    return start_time + np.concatenate([[0.0], np.cumsum(durations)])
