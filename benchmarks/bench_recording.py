"""Recording speed and memory: MCAP frames written and read per second, bytes per frame, and the peak
memory of `emoglove simulate`, `convert` and `transfer` on long recordings.

A 1000 Hz glove needs the writer to keep up with 1000 frames/s with room to spare for the rest of
the app; the figure is how many times faster than that the writer runs (``record_over_1khz``).
The motion is the synthetic corpus (a real-looking hand), the writer flushes and fsyncs every
0.25 s of wall clock as in a live recording. Medians over repeats; spreads are interquartile ranges.

Memory (``memory=True``): each command runs in its own process on a ten-minute 1 kHz recording
(600,000 frames) and on an hour at 120 Hz (432,000 frames), both made by `emoglove simulate`; the
figure is that process's peak resident set size (its ``VmHWM``, see :func:`peak_rss_mb`), in MB. The target is
300 MB each: memory must not grow with the length of the file. Wall times are reported beside them
(the machine's load shows in them).
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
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


#: (name, seconds, rate) of the long recordings the memory figures are measured on
LONG_RECORDINGS = (("10min_1khz", 600, 1000), ("1h_120hz", 3600, 120))


def peak_rss_mb(args: list[str]) -> tuple[float, float]:
    """Run ``python -m emoglove ARGS`` in its own process; its peak RSS (MB) and wall time (s).

    The peak is the child's ``VmHWM`` (its resident high-water mark since it started the program),
    read every 20 ms until it exits. Not ``os.wait4``'s ``ru_maxrss``: that keeps the size the child
    had before its exec, which is this process's (the benchmark runner's, hundreds of MB after the GUI
    figures), and every command then read as that."""
    root = str(Path(__file__).resolve().parents[1])
    env = {**os.environ, "PYTHONPATH": root + os.pathsep + os.environ.get("PYTHONPATH", "")}
    start = time.perf_counter()
    with tempfile.TemporaryFile() as errors:  # a file, not a pipe: a pipe left unread blocks the child
        proc = subprocess.Popen([sys.executable, "-m", "emoglove", *args], env=env,
                                stdout=subprocess.DEVNULL, stderr=errors)
        peak_kb = 0
        while proc.poll() is None:
            peak_kb = max(peak_kb, _high_water_kb(proc.pid))
            time.sleep(0.02)
        wall = time.perf_counter() - start
        if proc.returncode != 0:
            errors.seek(0)
            raise RuntimeError(f"emoglove {' '.join(args)} failed: {errors.read().decode()[-400:]}")
    return peak_kb / 1024.0, wall


def _high_water_kb(pid: int) -> int:
    """``VmHWM`` of process ``pid`` in kB (0 once it has gone)."""
    try:
        with open(f"/proc/{pid}/status") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1])
    except OSError:
        pass
    return 0


def bench_memory(recordings=LONG_RECORDINGS) -> dict:
    out: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, seconds, rate in recordings:
            src, folder = Path(tmp) / f"{name}.mcap", Path(tmp)
            jobs = {
                "simulate": ["simulate", "--seconds", str(seconds), "--rate", str(rate), "--out", str(src)],
                "convert": ["convert", str(src), str(folder / f"{name}.csv")],
                "transfer": ["transfer", str(src), "--to", "sad", "--out", str(folder / f"{name}_sad.mcap")],
            }
            for job, args in jobs.items():
                rss, wall = peak_rss_mb(args)
                out[f"{job}_{name}_peak_rss_mb"] = rss
                out[f"{job}_{name}_wall_s"] = wall
            out[f"mcap_{name}_mb"] = src.stat().st_size / 1e6
    return out


def bench(repeats: int = 5, frames: int = 5000, memory: bool = True) -> dict:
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
    figures = bench_memory() if memory else {}
    return {
        **figures,
        "record_frames_per_s": record,
        "record_frames_per_s_spread": _iqr(write_rates),
        "record_over_1khz": record / 1000.0,
        "read_frames_per_s": statistics.median(read_rates),
        "mcap_bytes_per_frame": statistics.median(sizes),
    }


if __name__ == "__main__":
    for key, value in bench().items():
        print(f"{key}: {value:.4g}")
