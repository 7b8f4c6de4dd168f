"""Full-body transfer speed on a long take: seconds of CPU per minute of motion (shipped model, 1 thread).

The take is the trimmed fixture walk repeated end to end (the hips' travel continued) to one minute at
30 fps; ``body_transfer_s_per_min`` is the median of three runs of ``BodyTransfer.transfer`` (windows,
generator, Eq. 6, spline, write-back on the input skeleton).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from glove_io.bvh import read_bvh
from realtime.body.transfer import BodyTransfer

WALK = Path(__file__).resolve().parents[1] / "tests" / "fixtures" / "body" / "bandai" / "data" / \
    "dataset-1_walk_normal_001.bvh"


def long_take(seconds: float = 60.0):
    m = read_bvh(WALK)
    cols = m.position_columns(0) + m.position_columns(1)
    step = np.zeros(m.n_channels)
    step[cols] = m.data[-1, cols] - m.data[0, cols]
    reps = int(np.ceil(seconds / m.frame_time / m.n_frames))
    data = np.concatenate([m.data + k * step for k in range(reps)])[: int(round(seconds / m.frame_time))]
    return m.with_data(data)


def bench(repeats: int = 3) -> dict:
    take = long_take(60.0)
    model = BodyTransfer.from_onnx(threads=1)
    model.transfer(take.slice(0, 200), "sad")  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        model.transfer(take, "sad")
        times.append(time.perf_counter() - t0)
    return {"body_transfer_s_per_min": round(float(np.median(times)), 2),
            "body_transfer_s_per_min_spread": round(float(np.subtract(*np.percentile(times, [75, 25]))), 2)}


if __name__ == "__main__":
    print(bench())
