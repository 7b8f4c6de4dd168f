"""Record two devices, one per hand, into one MCAP file (per-hand topics, ``glove_io.recording.mcap_io``).

Each device is read on its own thread (it owns its device); frames come to the calling thread through
a queue, and that thread alone owns the writer. Stops drain: when the duration passes, ``stop`` is
set, or every device has finished, the reader threads stop, what they read is written, then the file
is closed. Open the devices with :func:`glove_io.devices.hands.open_hand_devices`, which makes sure
they are one left and one right hand.
"""

from __future__ import annotations

import logging
import os
import queue
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from glove_io.device import Device, DeviceStats
from glove_io.recording.mcap_io import RecordingWriter

log = logging.getLogger(__name__)


@dataclass
class HandsProgress:
    path: Path
    elapsed_s: float
    frames: dict[str, int]  # hand -> frames written
    stats: dict[str, DeviceStats]  # hand -> its device's stats
    stopped_by: str = ""  # "", "duration", "finished", "stop", "error"
    file_bytes: int = 0
    errors: list[str] = field(default_factory=list)  # reader threads that failed


def record_hands(devices: Sequence[Device], out: str | os.PathLike, *, duration_s: float | None = None,
                 stop: threading.Event | None = None,
                 progress: Callable[[HandsProgress], None] | None = None,
                 progress_interval_s: float = 0.25, meta: dict | None = None) -> HandsProgress:
    """Record opened devices whose ``hand`` differ (left and right) to ``out``; the devices stay open."""
    hands = [d.hand for d in devices]
    if len(devices) != 2 or sorted(hands, key=str) != ["left", "right"]:
        raise ValueError(f"record_hands needs one left and one right device, got {hands}")
    stop = stop or threading.Event()
    halt = threading.Event()  # tells the reader threads to stop
    frames_q: queue.Queue = queue.Queue(maxsize=10000)
    errors: list[str] = []
    path = Path(out)
    writer = RecordingWriter(path, " | ".join(d.url for d in devices), meta,
                             hands={d.hand: d.url for d in devices})

    def reader(device: Device) -> None:
        try:
            while not halt.is_set() and not device.finished:
                batch = device.read(timeout=0.05)
                if batch:
                    frames_q.put(batch)
        except Exception as exc:  # a reader's fault ends the recording, the file is kept
            log.exception("reading %s", device.url)
            errors.append(f"{device.url}: {exc}")
            halt.set()

    threads = [threading.Thread(target=reader, args=(d,), name=f"record-{d.hand}", daemon=True)
               for d in devices]
    counts = {d.hand: 0 for d in devices}
    start = time.monotonic()
    last_report = start
    stopped_by = ""

    def drain(wait_s: float) -> None:
        try:
            batch = frames_q.get(timeout=wait_s)
        except queue.Empty:
            return
        while True:
            for frame in batch:
                writer.write_frame(frame)
                counts["left" if frame.left_hand else "right"] += 1
            try:
                batch = frames_q.get_nowait()
            except queue.Empty:
                return

    def snapshot(why: str) -> HandsProgress:
        return HandsProgress(path, time.monotonic() - start, dict(counts),
                             {d.hand: d.stats() for d in devices}, why, errors=list(errors))

    try:
        for t in threads:
            t.start()
        while not stopped_by:
            drain(0.05)
            writer.flush_if_due()
            now = time.monotonic()
            if stop.is_set():
                stopped_by = "stop"
            elif errors:
                stopped_by = "error"
            elif duration_s is not None and now - start >= duration_s:
                stopped_by = "duration"
            elif all(d.finished for d in devices):
                stopped_by = "finished"
            if progress and (stopped_by or now - last_report >= progress_interval_s):
                last_report = now
                progress(snapshot(stopped_by))
    finally:
        halt.set()
        for t in threads:
            t.join(5.0)
        drain(0.0)  # what the readers had read before they stopped
        writer.set_device_stats({d.hand: d.stats().as_dict() for d in devices})
        writer.close()
    final = snapshot(stopped_by or "error")
    final.file_bytes = path.stat().st_size
    return final
