"""MCAP recordings: a writer that survives SIGKILL, and a reader that recovers truncated files.

Crash safety: the ``mcap`` writer only puts a chunk on disk when it is full (``chunk_size`` bytes),
so at 120 Hz a 1 MiB chunk would hold minutes. :class:`RecordingWriter` instead ends the chunk on a
timer (``Writer.flush()``, every ``flush_interval_s`` = 0.25 s) and fsyncs, so a killed process
loses at most the frames of the chunk in progress. A killed file has no summary or footer; the
reader walks the records in order (``mcap.stream_reader.StreamReader``, which needs no footer)
and keeps every chunk whose CRC checks, reporting where and why the file stops.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import struct
import time
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import zstandard  # a dependency of mcap; its errors mark a damaged chunk
from mcap.exceptions import McapError, RecordLengthLimitExceeded
from mcap.records import Channel, Chunk, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from glove_io.errors import BadInput, BadRecording
from glove_io.frame import Frame
from glove_io.motion import HandMotion
from glove_io.recording import mcap_schema as ms
from glove_io.skeleton import N_CHANNELS, N_JOINTS

MCAP_MAGIC = b"\x89MCAP0\r\n"
_U32 = 1 << 32


class RecordingWriter:
    """Writes one session: raw frames, gesture segments, transferred frames, metadata.

    ``log_time`` of every message is wall-clock nanoseconds: the writer maps the host monotonic
    clock (``Frame.host_time_s``) to the wall clock at open, so Foxglove shows real times.
    ``host_time_base_s``/``epoch_ns`` override that mapping (converting a file: times from 0).
    Chunks end at least every ``flush_interval_s`` seconds of ``clock`` (checked on every write and
    on :meth:`flush_if_due`), each followed by an fsync.
    Use from one thread; ``close()`` is idempotent; also a context manager.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        device_url: str = "",
        meta: dict | None = None,
        *,
        flush_interval_s: float = 0.25,
        time_origin_s: float = 0.0,
        host_time_base_s: float | None = None,
        epoch_ns: int | None = None,
        clock: Callable[[], float] = time.monotonic,
        hands: dict[str, str] | None = None,
    ) -> None:
        self.path = Path(path)
        # two hands: hand -> device URL; every message goes to its hand's channels
        self.hands = dict(hands) if hands else None
        self._clock = clock  # what the flush timer reads (a test can drive it)
        self.device_url = device_url
        self.flush_interval_s = flush_interval_s
        self.frames_written = 0
        self.segments_written = 0
        self.transferred_written = 0
        self._first_host_s: float | None = None
        self._last_host_s: float | None = None
        self._device_stats: dict | None = None
        self._calibration_written = False
        self._closed = False
        self._epoch_ns = time.time_ns() if epoch_ns is None else int(epoch_ns)
        self._host_base_s = time.monotonic() if host_time_base_s is None else float(host_time_base_s)
        try:
            self._file = open(self.path, "wb")  # noqa: SIM115 (closed in close())
        except OSError as exc:
            raise BadInput(f"{self.path}: cannot write: {exc.strerror or exc}") from None
        # chunk_size is only a ceiling here: chunks end on the flush timer long before.
        self._writer = Writer(self._file, chunk_size=4 << 20, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library=f"emoglove {ms.app_version()}")
        self._channels: dict[str, int] = {}
        if self.hands is not None and not set(self.hands) <= set(ms.HANDS):
            raise ValueError(f"hands {sorted(self.hands)}: expected {' and/or '.join(ms.HANDS)}")
        for topic, (schema_name, schema) in ms.SCHEMAS.items():
            schema_id = self._writer.register_schema(
                schema_name, "jsonschema", json.dumps(schema).encode()
            )
            for name in ([ms.hand_topic(h, topic) for h in self.hands] if self.hands else [topic]):
                self._channels[name] = self._writer.register_channel(name, "json", schema_id)
        # An explicit epoch (a converted file) has no wall-clock start to report.
        started = "" if epoch_ns is not None else _dt.datetime.fromtimestamp(
            self._epoch_ns / 1e9, _dt.UTC).isoformat()
        self._writer.add_metadata(
            ms.RECORDING_METADATA, ms.recording_metadata(device_url, started, time_origin_s)
        )
        self._writer.add_metadata(ms.SKELETON_METADATA, ms.skeleton_metadata())
        if meta:
            self._writer.add_metadata(ms.USER_METADATA, ms.to_metadata_values(meta))
        if self.hands:
            self._writer.add_metadata(ms.HANDS_METADATA, {h: str(u) for h, u in self.hands.items()})
        self._pending = 0
        self._last_flush = clock()
        self._sync()

    # -- messages ---------------------------------------------------------------------------
    def write_frame(self, frame: Frame) -> None:
        """One raw frame from the device."""
        host = float(frame.host_time_s)
        if self._first_host_s is None:
            self._first_host_s = host
        self._last_host_s = host
        payload = {
            "seq": int(frame.seq),
            "device_time_us": int(frame.device_time_us),
            "host_time_s": host,
            "left_hand": bool(frame.left_hand),
            "angles": _angles_list(frame.angles),
        }
        raw = frame.extras.get("raw_angles")  # a calibrated device keeps the glove's own readings
        if raw is not None:
            payload["raw_angles"] = _angles_list(raw)
            if not self._calibration_written and frame.extras.get("calibration") is not None:
                self._writer.add_metadata(ms.CALIBRATION_METADATA,
                                          ms.to_metadata_values({"profile": frame.extras["calibration"]}))
                self._calibration_written = True
        self._add(self._topic(ms.FRAMES_TOPIC, frame.left_hand), host, payload, int(frame.seq))
        self.frames_written += 1

    def write_segment(self, segment: dict) -> None:
        """One gesture segment: at least ``index``, ``start_s``, ``end_s`` (host clock seconds)."""
        missing = [k for k in ("index", "start_s", "end_s") if k not in segment]
        if missing:
            raise ValueError(f"segment without {', '.join(missing)}: {segment!r}")
        if self.hands and segment.get("hand") not in self.hands:
            raise ValueError(f"a two-hand recording needs each segment's hand: {segment!r}")
        topic = self._topic(ms.SEGMENTS_TOPIC, segment.get("hand") == "left")
        self._add(topic, float(segment["end_s"]), segment, int(segment["index"]))
        self.segments_written += 1

    def write_transferred(self, frame: Frame, gesture_index: int, emotion: str, strength: float) -> None:
        """One frame of a transferred gesture (``frame.host_time_s`` = when it is shown)."""
        payload = {
            "gesture_index": int(gesture_index),
            "emotion": str(emotion),
            "strength": float(strength),
            "seq": int(frame.seq),
            "host_time_s": float(frame.host_time_s),
            "left_hand": bool(frame.left_hand),
            "angles": _angles_list(frame.angles),
        }
        self._add(self._topic(ms.TRANSFERRED_TOPIC, frame.left_hand), float(frame.host_time_s), payload,
                  int(frame.seq))
        self.transferred_written += 1

    def set_device_stats(self, stats: dict) -> None:
        """The device's final stats (``DeviceStats.as_dict()``), written as metadata at close."""
        self._device_stats = dict(stats)

    @property
    def duration_s(self) -> float:
        """Host-clock span of the frames written so far."""
        if self._first_host_s is None or self._last_host_s is None:
            return 0.0
        return self._last_host_s - self._first_host_s

    # -- durability -------------------------------------------------------------------------
    def flush_if_due(self) -> None:
        """End the chunk in progress if it is older than ``flush_interval_s`` (call it when idle too)."""
        if self._pending and self._clock() - self._last_flush >= self.flush_interval_s:
            self.flush()

    def flush(self) -> None:
        """End the chunk in progress and put it on disk (fsync)."""
        self._writer.flush()
        self._sync()
        self._pending = 0
        self._last_flush = self._clock()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self._device_stats is not None:
            self._writer.add_metadata(ms.DEVICE_STATS_METADATA, ms.to_metadata_values(self._device_stats))
        self._writer.finish()
        self._sync()
        self._file.close()

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _topic(self, topic: str, left_hand: bool) -> str:
        if self.hands is None:
            return topic
        hand = "left" if left_hand else "right"
        if hand not in self.hands:
            raise ValueError(f"{self.path}: a {hand}-hand message, but the recording holds "
                             f"{', '.join(self.hands)}")
        return ms.hand_topic(hand, topic)

    def _add(self, topic: str, host_time_s: float, payload: dict, sequence: int) -> None:
        if self._closed:
            raise ValueError(f"{self.path}: recording already closed")
        data = json.dumps(payload, separators=(",", ":"), default=ms.jsonable).encode()
        log_time = max(0, self._epoch_ns + round((host_time_s - self._host_base_s) * 1e9))
        self._writer.add_message(self._channels[topic], log_time, data, log_time, sequence & 0xFFFFFFFF)
        self._pending += 1
        self.flush_if_due()

    def _sync(self) -> None:
        self._file.flush()
        os.fsync(self._file.fileno())


def _angles_list(angles: np.ndarray) -> list[float]:
    return np.round(np.asarray(angles, dtype=np.float64).reshape(N_CHANNELS), 4).tolist()


# ------------------------------------------------------------------------------------------------
@dataclass
class Recovery:
    """How much of the file was readable. ``complete`` files end with a footer and the magic."""

    file_bytes: int
    valid_bytes: int  # end of the last record that was read whole
    complete: bool
    fault: str = ""  # why reading stopped early ("" when complete)


@dataclass
class Recording:
    path: Path
    motion: HandMotion  # the raw frames
    segments: list[dict]
    transferred: dict[int, HandMotion]  # gesture index -> its transferred frames (meta: emotion, strength)
    metadata: dict[str, dict[str, str]]
    recovery: Recovery
    device_url: str = ""
    device_stats: dict = field(default_factory=dict)
    app_version: str = ""
    #: a two-hand recording: "left"/"right" -> that hand's recording (``motion`` etc. above are the
    #: right hand's); empty for a one-hand file
    hands: dict[str, Recording] = field(default_factory=dict)

    @property
    def truncated(self) -> bool:
        return not self.recovery.complete

    def recovery_message(self) -> str:
        """One line saying what was recovered from a damaged file ("" for a complete one)."""
        if self.recovery.complete:
            return ""
        r = self.recovery
        return (f"{self.path}: {r.fault}; recovered {len(self.motion)} frames, "
                f"{self.motion.duration:.2f} s from the complete chunks (bytes 0-{r.valid_bytes} "
                f"of {r.file_bytes})")


# What mcap's parsers raise on damaged bytes (lz4 raises RuntimeError); any of them ends the scan.
_READ_FAULTS = (McapError, EOFError, struct.error, ValueError, zlib.error, zstandard.ZstdError, RuntimeError,
                MemoryError, KeyError, TypeError)


def read_recording(path: str | os.PathLike, *, strict: bool = False) -> Recording:
    """Read an emoglove MCAP recording, recovering a truncated one up to its last complete chunk.

    Raises :class:`BadRecording` for a file that is not MCAP, an MCAP file that is not an emoglove
    recording, a damaged file with no frames left to recover, or (``strict``) any damaged file.
    """
    path = Path(path)
    try:
        file_bytes = path.stat().st_size
        f = open(path, "rb")  # noqa: SIM115
    except OSError as exc:
        raise BadRecording(f"{path}: cannot open: {exc.strerror or exc}") from None
    with f:
        head = f.read(len(MCAP_MAGIC))
        if head != MCAP_MAGIC:
            found = head.hex(" ") if head else "an empty file"
            raise BadRecording(f"{path}: not an MCAP file: byte 0 should start the MCAP magic "
                               f"{MCAP_MAGIC.hex(' ')}, found {found}")
        f.seek(0)
        scan = _scan(path, f, file_bytes)
    if strict and not scan.recovery.complete:
        raise BadRecording(f"{path}: {scan.recovery.fault}")
    return scan.to_recording(path)


@dataclass
class _Scan:
    recovery: Recovery
    channels: dict[int, Channel] = field(default_factory=dict)
    schemas: dict[int, Schema] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    frames: list[dict] = field(default_factory=list)
    segments: list[dict] = field(default_factory=list)
    transferred: list[dict] = field(default_factory=list)
    per_hand: dict[str, dict[str, list[dict]]] = field(default_factory=dict)  # hand -> topic -> messages
    chunks: int = 0
    footer: bool = False

    def to_recording(self, path: Path) -> Recording:
        topics = {c.topic: c for c in self.channels.values()}
        hand_frames = [ms.HAND_TOPICS[t][0] for t in topics if ms.HAND_TOPICS.get(t, ("", ""))[1]
                       == ms.FRAMES_TOPIC]
        if ms.FRAMES_TOPIC not in topics and hand_frames:
            return self._two_hands(path, [h for h in ms.HANDS if h in hand_frames])
        frames_channel = topics.get(ms.FRAMES_TOPIC)
        if frames_channel is None:
            if not self.recovery.complete:
                raise BadRecording(f"{path}: {self.recovery.fault}; no complete chunk of frames "
                                   "before it, nothing to recover")
            found = ", ".join(sorted(topics)) or "no channels"
            raise BadRecording(f"{path}: not an emoglove recording: no {ms.FRAMES_TOPIC} channel "
                               f"(found {found}); expected channels {', '.join(ms.TOPICS)}")
        schema = self.schemas.get(frames_channel.schema_id)
        if (frames_channel.message_encoding != "json" or schema is None
                or schema.name != ms.FRAME_SCHEMA_NAME):
            got = f"encoding {frames_channel.message_encoding!r}, schema {schema.name if schema else None!r}"
            raise BadRecording(f"{path}: not an emoglove recording: {ms.FRAMES_TOPIC} has {got}; "
                               f"expected json messages with schema {ms.FRAME_SCHEMA_NAME}")
        if not self.frames and not self.recovery.complete:
            raise BadRecording(f"{path}: {self.recovery.fault}; no complete chunk of frames before it, "
                               "nothing to recover")
        rec_meta = self.metadata.get(ms.RECORDING_METADATA, {})
        return self._recording(path, self.frames, self.segments, self.transferred,
                               rec_meta.get("device_url", ""))

    def _two_hands(self, path: Path, hands: list[str]) -> Recording:
        got_frames = any(self.per_hand.get(h, {}).get(ms.FRAMES_TOPIC) for h in hands)
        if not got_frames and not self.recovery.complete:
            raise BadRecording(f"{path}: {self.recovery.fault}; no complete chunk of frames before it, "
                               "nothing to recover")
        urls = self.metadata.get(ms.HANDS_METADATA, {})
        by_hand = {}
        for hand in hands:
            lists = self.per_hand.get(hand, {})
            by_hand[hand] = self._recording(path, lists.get(ms.FRAMES_TOPIC, []),
                                            lists.get(ms.SEGMENTS_TOPIC, []),
                                            lists.get(ms.TRANSFERRED_TOPIC, []), urls.get(hand, ""))
            by_hand[hand].motion.meta["hand"] = hand
        main = by_hand.get("right") or by_hand[hands[0]]
        main.hands = by_hand
        return main

    def _recording(self, path: Path, frames: list[dict], segments: list[dict], transferred: list[dict],
                   device_url: str) -> Recording:
        rec_meta = self.metadata.get(ms.RECORDING_METADATA, {})
        origin = float(rec_meta.get("time_origin_s", "0") or 0.0)
        motion = _frames_to_motion(path, frames, origin)
        motion.meta.update({"source": str(path), "device_url": device_url})
        motion.meta.update(_decode_values(self.metadata.get(ms.USER_METADATA, {})))
        host0 = frames[0]["host_time_s"] if frames else 0.0
        recording = Recording(
            path=path,
            motion=motion,
            segments=segments,
            transferred=_transferred_by_gesture(path, transferred, host0, origin),
            metadata=self.metadata,
            recovery=self.recovery,
            device_url=device_url,
            device_stats=_decode_values(self.metadata.get(ms.DEVICE_STATS_METADATA, {})),
            app_version=rec_meta.get("app_version", ""),
        )
        if recording.truncated:
            motion.meta["truncated"] = True
            motion.meta["recovery"] = recording.recovery_message()
        return recording


def _scan(path: Path, f, file_bytes: int) -> _Scan:
    scan = _Scan(Recovery(file_bytes=file_bytes, valid_bytes=0, complete=False))
    reader = StreamReader(f, emit_chunks=True, validate_crcs=True, record_size_limit=max(file_bytes, 1))
    records = reader.records
    start = len(MCAP_MAGIC)  # checked by the caller; the first record follows it
    while True:
        try:
            record = next(records)
        except StopIteration:
            scan.recovery.complete = scan.footer
            if not scan.footer:
                scan.recovery.fault = f"truncated at byte {file_bytes}: no footer"
            break
        except _READ_FAULTS as exc:
            scan.recovery.fault = (f"truncated at byte {file_bytes}: the closing magic after the footer "
                                   "is missing (all data present)" if scan.footer
                                   else _describe_fault(exc, start, file_bytes, f.tell()))
            break
        if isinstance(record, Chunk):
            try:
                inner = breakup_chunk(record, validate_crc=True)
            except _READ_FAULTS as exc:
                scan.recovery.fault = f"damaged chunk at byte {start} ({_short(exc)})"
                break
            for item in inner:
                _take(path, scan, item, start)
            scan.chunks += 1
        else:
            _take(path, scan, record, start)
        start = f.tell()
        scan.recovery.valid_bytes = start
    if scan.recovery.complete:
        scan.recovery.valid_bytes = file_bytes
    return scan


def _take(path: Path, scan: _Scan, record: object, offset: int) -> None:
    if isinstance(record, Schema):
        scan.schemas[record.id] = record
    elif isinstance(record, Channel):
        scan.channels[record.id] = record
    elif isinstance(record, Metadata):
        scan.metadata[record.name] = dict(record.metadata)
    elif isinstance(record, Footer):
        scan.footer = True
    elif isinstance(record, Message):
        channel = scan.channels.get(record.channel_id)
        if channel is None or (channel.topic not in ms.TOPICS and channel.topic not in ms.HAND_TOPICS):
            return  # a foreign topic in our file: ignored
        try:
            payload = json.loads(record.data)
        except (ValueError, UnicodeDecodeError):
            raise BadRecording(f"{path}: a {channel.topic} message in the chunk at byte {offset} is not "
                               "JSON; expected an emoglove recording") from None
        if not isinstance(payload, dict):
            raise BadRecording(f"{path}: a {channel.topic} message in the chunk at byte {offset} is not "
                               "a JSON object")
        hand, topic = ms.HAND_TOPICS.get(channel.topic, ("", channel.topic))
        if hand:  # a two-hand recording
            lists = scan.per_hand.setdefault(hand, {})
            checked = payload if topic == ms.SEGMENTS_TOPIC else _checked_frame(path, payload, offset,
                                                                                 channel.topic)
            lists.setdefault(topic, []).append(checked)
        elif topic == ms.FRAMES_TOPIC:
            scan.frames.append(_checked_frame(path, payload, offset, channel.topic))
        elif topic == ms.SEGMENTS_TOPIC:
            scan.segments.append(payload)
        else:
            scan.transferred.append(_checked_frame(path, payload, offset, channel.topic))


def _checked_frame(path: Path, payload: dict, offset: int, topic: str) -> dict:
    angles = payload.get("angles")
    if not isinstance(angles, list) or len(angles) != N_CHANNELS or "host_time_s" not in payload:
        raise BadRecording(f"{path}: a {topic} message in the chunk at byte {offset} lacks host_time_s "
                           f"or {N_CHANNELS} angles; expected schema {ms.FRAME_SCHEMA_NAME}")
    try:  # an array now: a list of 81 Python floats costs four times the memory
        payload["angles"] = np.asarray(angles, dtype=np.float64)
    except (TypeError, ValueError):
        raise BadRecording(f"{path}: a {topic} message in the chunk at byte {offset} has non-numeric "
                           "angles") from None
    return payload


def _describe_fault(exc: BaseException, start: int, file_bytes: int, position: int) -> str:
    if start >= file_bytes:
        return f"truncated at byte {file_bytes}: the file ends without its summary and footer"
    # A record whose length runs past the end of the file (the reader's size limit is the file
    # size) is a truncation too, not damage.
    if position >= file_bytes or isinstance(exc, RecordLengthLimitExceeded):
        return f"truncated at byte {file_bytes}, inside the record that starts at byte {start}"
    return f"damaged record at byte {start} ({_short(exc)})"


def _short(exc: BaseException) -> str:
    text = str(exc).splitlines()[0] if str(exc) else ""
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _decode_values(values: dict[str, str]) -> dict:
    out: dict = {}
    for key, text in values.items():
        try:
            out[key] = json.loads(text)
        except ValueError:
            out[key] = text
    return out


def _recording_times(device_us: np.ndarray, host_s: np.ndarray) -> np.ndarray:
    """Seconds from the first frame: the device clock (u32 wrap undone) when it advances, else host."""
    if len(device_us) > 1:
        steps = np.diff(device_us)
        steps[steps < -(_U32 // 2)] += _U32  # a 32-bit microsecond clock wraps every 71.6 minutes
        if np.all(steps > 0):
            return np.concatenate([[0], np.cumsum(steps)]) * 1e-6
    return host_s - host_s[0] if len(host_s) else host_s


def _frames_to_motion(path: Path, frames: list[dict], origin: float) -> HandMotion:
    if not frames:
        return HandMotion(np.zeros(0), np.zeros((0, N_JOINTS, 3)))
    try:
        angles = np.array([f["angles"] for f in frames], dtype=np.float64).reshape(-1, N_JOINTS, 3)
        seq = np.array([f.get("seq", i) for i, f in enumerate(frames)], dtype=np.int64)
        dev = np.array([f.get("device_time_us", 0) for f in frames], dtype=np.int64)
        host = np.array([f["host_time_s"] for f in frames], dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise BadRecording(f"{path}: {ms.FRAMES_TOPIC} holds a frame with non-numeric fields "
                           f"({_short(exc)})") from None
    left = bool(frames[0].get("left_hand", False))
    meta: dict = {}
    if all("raw_angles" in f for f in frames):  # a calibrated device: the glove's own readings too
        try:
            meta["raw_angles"] = np.array([f["raw_angles"] for f in frames], dtype=np.float64).reshape(
                -1, N_JOINTS, 3)
        except (TypeError, ValueError):
            pass  # the calibrated angles are what the session used; damaged raw ones are left out
    return HandMotion(_recording_times(dev, host) + origin, angles, left, seq, dev, meta)


def _transferred_by_gesture(path: Path, frames: list[dict], host0: float,
                            origin: float) -> dict[int, HandMotion]:
    groups: dict[int, list[dict]] = {}
    for f in frames:
        groups.setdefault(int(f.get("gesture_index", -1)), []).append(f)
    out = {}
    for index, group in groups.items():
        angles = np.array([g["angles"] for g in group], dtype=np.float64).reshape(-1, N_JOINTS, 3)
        times = np.array([g["host_time_s"] for g in group], dtype=np.float64) - host0 + origin
        seq = np.array([g.get("seq", i) for i, g in enumerate(group)], dtype=np.int64)
        meta = {"gesture_index": index, "emotion": group[0].get("emotion", ""),
                "strength": group[0].get("strength", 1.0), "source": str(path)}
        out[index] = HandMotion(times, angles, bool(group[0].get("left_hand", False)), seq, None, meta)
    return out
