"""Recording speed (BRIEF §5, §10, issue 3): MCAP frames written and read per second, bytes per frame.

A 1000 Hz glove needs the writer to keep up with 1000 frames/s with room to spare for the rest of
the app; the figure is how many times faster than that the writer runs (``record_over_1khz``).
The motion is the synthetic corpus (a real-looking hand), the writer flushes and fsyncs every
0.25 s of wall clock as in a live recording. Medians over repeats; spreads are interquartile ranges.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

from glove_io.recording import RecordingWriter, read_recording
from glove_io.synth import generate_gesture


def _iqr(xs: list[float]) -> float:
    if len(xs) < 2:
        return 0.0
    q = statistics.quantiles(xs, n=4)
    return q[2] - q[0]


def bench(repeats: int = 5, frames: int = 5000) -> dict:
    motion = generate_gesture("gripping", "happy", rate=1000.0)
    clip = list(motion.to_frames())
    source = [clip[i % len(clip)] for i in range(frames)]
    write_rates, read_rates, sizes = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.mcap"
        for _ in range(repeats):
            start = time.perf_counter()
            with RecordingWriter(path, "sim://?rate=1000") as writer:
                for frame in source:
                    writer.write_frame(frame)
            write_rates.append(frames / (time.perf_counter() - start))
            sizes.append(path.stat().st_size / frames)
            start = time.perf_counter()
            assert len(read_recording(path).motion) == frames
            read_rates.append(frames / (time.perf_counter() - start))
    record = statistics.median(write_rates)
    return {
        "record_frames_per_s": record,
        "record_frames_per_s_spread": _iqr(write_rates),
        "record_over_1khz": record / 1000.0,
        "read_frames_per_s": statistics.median(read_rates),
        "mcap_bytes_per_frame": statistics.median(sizes),
    }


if __name__ == "__main__":
    for key, value in bench().items():
        print(f"{key}: {value:.4g}")
