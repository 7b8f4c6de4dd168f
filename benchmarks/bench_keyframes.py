"""Keyframing speed: a 1000-frame, 81-channel gesture to k = 9 in under 5 ms.

The gesture is a synthetic hand-like motion (a smooth random walk per channel, degrees, at 120 Hz), so the
optimal method takes its large-N path (grid + greedy candidates, then windowed refinement). Each repeat is
timed alone; the figure is the median of wall-clock times, the spread the interquartile range.
``keyframes_cpu_ms`` is the same median in process CPU time: on a machine shared with other jobs the wall
clock also counts time spent waiting for a core, the CPU time does not.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from realtime.keyframes import interpolation_error, select_keyframes

N_FRAMES, N_CHANNELS, K = 1000, 81, 9


def gesture(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    steps = rng.normal(size=(N_FRAMES, N_CHANNELS))
    smooth = np.cumsum(np.cumsum(steps, axis=0), axis=0)  # twice integrated: smooth, with turns
    return np.arange(N_FRAMES) / 120.0, 60.0 * smooth / np.abs(smooth).max()


def _times_ms(values: np.ndarray, times: np.ndarray, method: str, repeats: int,
              clock=time.perf_counter) -> list[float]:
    select_keyframes(values, K, method, times=times)  # warm-up
    out = []
    for _ in range(repeats):
        start = clock()
        select_keyframes(values, K, method, times=times)
        out.append((clock() - start) * 1e3)
    return out


def _iqr(xs: list[float]) -> float:
    q = statistics.quantiles(xs, n=4)
    return q[2] - q[0]


def bench(repeats: int = 20) -> dict:
    times, values = gesture()
    optimal = _times_ms(values, times, "optimal", repeats)
    greedy = _times_ms(values, times, "greedy", repeats)
    cpu = _times_ms(values, times, "optimal", repeats, time.process_time)
    e_opt = interpolation_error(values, select_keyframes(values, K, "optimal", times=times), times)
    e_gre = interpolation_error(values, select_keyframes(values, K, "greedy", times=times), times)
    return {
        "keyframes_ms": statistics.median(optimal),
        "keyframes_ms_spread": _iqr(optimal),
        "keyframes_cpu_ms": statistics.median(cpu),
        "keyframes_greedy_ms": statistics.median(greedy),
        "keyframes_optimal_over_greedy_error": e_opt / e_gre,
    }


if __name__ == "__main__":
    for key, value in bench().items():
        print(f"{key}: {value:.4g}")
