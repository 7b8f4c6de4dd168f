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


def merge_hand_recordings(parts: dict[str, str | os.PathLike], out: str | os.PathLike) -> Path:
    """One two-hand MCAP from one-hand recordings (``{"left": a.mcap, "right": b.mcap}``): every message
    is copied byte for byte with its log time onto its hand's topics; metadata from the first part,
    device stats per hand. A damaged part is refused (BadRecording) and nothing is written."""
    import json

    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer

    from glove_io.errors import BadRecording
    from glove_io.recording import mcap_schema as ms
    from glove_io.recording.mcap_io import read_recording

    for hand, part in parts.items():
        if hand not in ms.HANDS:
            raise ValueError(f"hand {hand!r}: expected left or right")
        if read_recording(part).truncated:  # check before writing anything
            raise BadRecording(f"{part}: damaged; its hand cannot be merged (the file is kept as it is)")
    out = Path(out)
    tmp = out.with_name(out.name + ".merging")
    with open(tmp, "wb") as fh:
        writer = Writer(fh, chunk_size=4 << 20, compression=CompressionType.ZSTD)
        writer.start(profile="", library=f"emoglove {ms.app_version()}")
        schemas: dict[str, int] = {}
        channels: dict[str, int] = {}
        metadata_done = False
        stats: dict[str, object] = {}
        urls: dict[str, str] = {}
        for hand, part in parts.items():
            with open(part, "rb") as src:
                reader = make_reader(src)
                for record in reader.iter_metadata():
                    if record.name == ms.DEVICE_STATS_METADATA:
                        stats[hand] = {k: _json_or_text(v) for k, v in record.metadata.items()}
                    elif record.name == ms.RECORDING_METADATA:
                        urls[hand] = record.metadata.get("device_url", "")
                        if not metadata_done:
                            writer.add_metadata(record.name, dict(record.metadata))
                    elif not metadata_done:
                        writer.add_metadata(record.name, dict(record.metadata))
                metadata_done = True
                for schema, channel, message in reader.iter_messages():
                    if channel.topic not in ms.TOPICS:
                        continue
                    if schema.name not in schemas:
                        schemas[schema.name] = writer.register_schema(schema.name, schema.encoding,
                                                                      schema.data)
                    topic = ms.hand_topic(hand, channel.topic)
                    if topic not in channels:
                        channels[topic] = writer.register_channel(topic, channel.message_encoding,
                                                                  schemas[schema.name])
                    writer.add_message(channels[topic], message.log_time, message.data, message.publish_time,
                                       message.sequence)
        for hand in parts:  # a hand with no messages still gets its channels
            for topic in ms.TOPICS:
                name = ms.hand_topic(hand, topic)
                if name not in channels:
                    schema_name, schema = ms.SCHEMAS[topic]
                    if schema_name not in schemas:
                        schemas[schema_name] = writer.register_schema(schema_name, "jsonschema",
                                                                      json.dumps(schema).encode())
                    channels[name] = writer.register_channel(name, "json", schemas[schema_name])
        writer.add_metadata(ms.HANDS_METADATA, urls)
        writer.add_metadata(ms.DEVICE_STATS_METADATA, ms.to_metadata_values(stats))
        writer.finish()
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, out)
    return out


def _json_or_text(value: str) -> object:
    import json

    try:
        return json.loads(value)
    except ValueError:
        return value
