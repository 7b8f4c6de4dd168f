"""Record a device to MCAP until a duration passes, the source finishes, or someone asks to stop."""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from glove_io.device import Device, DeviceStats, open_device
from glove_io.recording.mcap_io import RecordingWriter


@dataclass
class RecordProgress:
    """What the recorder reports while it runs (and at the end)."""

    path: Path
    device_url: str
    elapsed_s: float  # wall time since recording started
    recorded_s: float  # span of the frames written (host clock)
    frames: int
    stats: DeviceStats
    stopped_by: str = ""  # "", "duration", "finished", "stop"
    file_bytes: int = 0

    @property
    def mean_rate(self) -> float:
        return self.frames / self.recorded_s if self.recorded_s > 0 else 0.0


def record_device(
    device: Device,
    out: str | os.PathLike,
    *,
    duration_s: float | None = None,
    stop: threading.Event | None = None,
    progress: Callable[[RecordProgress], None] | None = None,
    progress_interval_s: float = 0.25,
    meta: dict | None = None,
) -> RecordProgress:
    """Record an opened ``device`` to ``out``; the file is closed cleanly however the loop ends
    (the device is not closed: the caller opened it). Returns the final progress."""
    stop = stop or threading.Event()
    path = Path(out)
    writer = RecordingWriter(path, device.url, meta)
    start = time.monotonic()
    last_report = start
    stopped_by = ""
    try:
        while not stopped_by:
            for frame in device.read(timeout=0.05):
                writer.write_frame(frame)
            writer.flush_if_due()  # also when the device is quiet
            now = time.monotonic()
            if stop.is_set():
                stopped_by = "stop"
            elif duration_s is not None and now - start >= duration_s:
                stopped_by = "duration"
            elif device.finished:
                stopped_by = "finished"
            if progress and (stopped_by or now - last_report >= progress_interval_s):
                last_report = now
                progress(_progress(writer, device, start, stopped_by))
    finally:
        writer.set_device_stats(device.stats().as_dict())
        writer.close()
    final = _progress(writer, device, start, stopped_by or "error")
    final.file_bytes = path.stat().st_size
    return final


def record_url(url: str, out: str | os.PathLike, **kwargs) -> RecordProgress:
    """Open the device a URL names (DeviceOpenError if it cannot be), record, close it."""
    device = open_device(url)
    try:
        return record_device(device, out, **kwargs)
    finally:
        device.close()


def _progress(writer: RecordingWriter, device: Device, start: float, stopped_by: str) -> RecordProgress:
    return RecordProgress(writer.path, device.url, time.monotonic() - start, writer.duration_s,
                          writer.frames_written, device.stats(), stopped_by)
