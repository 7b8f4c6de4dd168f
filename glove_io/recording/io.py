"""Load and save a hand motion by file extension: ``.mcap``, ``.csv``, ``.bvh``."""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from glove_io.errors import BadRecording
from glove_io.motion import HandMotion
from glove_io.skeleton import N_JOINTS

log = logging.getLogger(__name__)

MOTION_EXTENSIONS: tuple[str, ...] = (".mcap", ".csv", ".bvh")
# meta keys that describe where a motion was read from, not the motion itself
_READ_ONLY_META = ("source", "truncated", "recovery", "device_url", "time_repairs")


def _extension(path: Path) -> str:
    ext = path.suffix.lower()
    if ext not in MOTION_EXTENSIONS:
        raise BadRecording(f"{path}: unknown file type {ext or '(no extension)'!r}; expected one of: "
                           + ", ".join(MOTION_EXTENSIONS))
    return ext


def load_motion(path: str | os.PathLike, *, strict: bool = False) -> HandMotion:
    """The hand motion in a recording (MCAP: the raw frames; a truncated file is recovered and
    ``meta["truncated"]``/``meta["recovery"]`` say so, unless ``strict``). Raises :class:`BadRecording`."""
    path = Path(path)
    ext = _extension(path)
    if not path.is_file():
        raise BadRecording(f"{path}: no such file")
    if ext == ".mcap":
        from glove_io.recording.mcap_io import read_recording

        motion = read_recording(path, strict=strict).motion
    elif ext == ".csv":
        from glove_io.recording.csv_io import read_csv

        motion = read_csv(path)
    else:
        from glove_io.recording.hand_bvh import read_hand_bvh

        motion = read_hand_bvh(path)
    if len(motion) == 0:
        raise BadRecording(f"{path}: the recording holds no frames")
    return motion


@dataclass
class MotionChunk:
    """Consecutive frames of a motion: times (n,) s, angles (n, 27, 3) degrees, and the device's seq
    and clock where the file has them."""

    times: np.ndarray
    angles: np.ndarray
    seq: np.ndarray | None = None
    device_time_us: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.times)


@dataclass
class MotionSummary:
    """What a streaming job wrote: frame count, time span and the meta it wrote."""

    frames: int
    duration: float
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return self.frames


class MotionSource:
    """A recording's frames chunk by chunk, by extension. MCAP is read as it streams (memory does not
    grow with the file); CSV and BVH are read whole, then handed on in chunks. ``meta`` is
    :func:`load_motion`'s, complete once :meth:`chunks` is exhausted; ``left_hand`` once it started."""

    def __init__(self, path: str | os.PathLike, *, strict: bool = False, chunk_frames: int = 4096) -> None:
        self.path = Path(path)
        ext = _extension(self.path)
        if not self.path.is_file():
            raise BadRecording(f"{self.path}: no such file")
        self.chunk_frames = chunk_frames
        self.left_hand = False
        self.frames = 0
        self._meta: dict = {}
        self._reader = None
        self._motion: HandMotion | None = None
        if ext == ".mcap":
            from glove_io.recording.mcap_io import RecordingReader

            self._reader = RecordingReader(self.path, strict=strict, chunk_frames=chunk_frames)
        elif ext == ".csv":
            from glove_io.recording.csv_io import read_csv

            self._motion = read_csv(self.path)
        else:
            from glove_io.recording.hand_bvh import read_hand_bvh

            self._motion = read_hand_bvh(self.path)

    @property
    def meta(self) -> dict:
        return self._reader.motion_meta() if self._reader is not None else self._meta

    @property
    def fraction_read(self) -> float:
        """How far reading has got (0..1), for progress bars."""
        if self._reader is not None:
            return self._reader.fraction_read
        return self.frames / max(len(self._motion), 1)

    def chunks(self) -> Iterator[MotionChunk]:
        if self._reader is not None:
            for c in self._reader.chunks():
                self.left_hand = c.left_hand
                self.frames += len(c)
                yield MotionChunk(c.times, c.angles, c.seq, c.device_time_us)
        else:
            m = self._motion
            self.left_hand, self._meta = m.left_hand, dict(m.meta)
            for a in range(0, len(m), self.chunk_frames):
                b = min(a + self.chunk_frames, len(m))
                self.frames += b - a
                yield MotionChunk(m.times[a:b], m.angles[a:b], None if m.seq is None else m.seq[a:b],
                                  None if m.device_time_us is None else m.device_time_us[a:b])
        if self.frames == 0:
            raise BadRecording(f"{self.path}: the recording holds no frames")

    def close(self) -> None:
        if self._reader is not None:
            self._reader.close()

    def __enter__(self) -> MotionSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class MotionSink:
    """Writes a motion chunk by chunk, by extension: MCAP (raw frames channel, a chunk every 0.25 s of
    the recording, so a half-copied file is read up to its last chunk) and CSV as the frames come;
    BVH (a uniform grid, its frame count in the header) when closed. ``meta`` (MCAP user metadata)
    is written at the start and again, complete, at :meth:`close`; :meth:`abort` removes the file."""

    def __init__(self, path: str | os.PathLike, meta: dict | None = None, left_hand: bool = False) -> None:
        self.path = Path(path)
        self.ext = _extension(self.path)
        self.meta = dict(meta or {})
        self.left_hand = left_hand
        self.frames = 0
        self.first_time: float | None = None
        self.last_time: float | None = None
        self._writer = None
        self._parts: list[MotionChunk] = []  # BVH only

    def write(self, times: np.ndarray, angles: np.ndarray, seq: np.ndarray | None = None,
              device_time_us: np.ndarray | None = None) -> None:
        n = len(times)
        if n == 0:
            return
        times = np.asarray(times, dtype=np.float64)
        if self.first_time is None:
            self.first_time = float(times[0])
            self._open()
        if self.ext == ".mcap":
            if device_time_us is None:  # whole microseconds from the first frame
                device_time_us = np.round((times - self.first_time) * 1e6).astype(np.int64)
            if seq is None:
                seq = np.arange(self.frames, self.frames + n)
            self._writer.write_frames(seq, device_time_us, times, angles, self.left_hand)
        elif self.ext == ".csv":
            self._writer.write(times, angles)
        else:
            self._parts.append(MotionChunk(times.copy(), np.array(angles, dtype=np.float64).reshape(n, -1)))
        self.frames += n
        self.last_time = float(times[-1])

    def _open(self) -> None:
        if self.ext == ".mcap":
            from glove_io.recording.mcap_io import RecordingWriter

            meta = {k: v for k, v in self.meta.items() if k not in _READ_ONLY_META}
            self._writer = RecordingWriter(self.path, str(self.meta.get("device_url", "")), meta,
                                           time_origin_s=self.first_time, host_time_base_s=0.0, epoch_ns=0,
                                           flush_interval_s=0.25, recording_clock=True)
        elif self.ext == ".csv":
            from glove_io.recording.csv_io import CsvWriter

            self._writer = CsvWriter(self.path)

    def close(self, meta: dict | None = None) -> MotionSummary:
        """Finish the file (``meta``: the complete metadata, e.g. known only at the end)."""
        if meta is not None:
            self.meta = dict(meta)
        if self.frames == 0:
            raise BadRecording(f"{self.path}: nothing to write (no frames)")
        if self.ext == ".mcap":
            self._writer.set_user_meta({k: v for k, v in self.meta.items() if k not in _READ_ONLY_META})
            self._writer.close()
        elif self.ext == ".csv":
            self._writer.close()
        else:
            from glove_io.recording.hand_bvh import write_hand_bvh

            parts, self._parts = self._parts, []
            angles = np.concatenate([p.angles for p in parts]).reshape(-1, N_JOINTS, 3)
            times = np.concatenate([p.times for p in parts])
            motion = HandMotion(times, angles, self.left_hand, meta=self.meta)
            write_hand_bvh(self.path, motion)
        return MotionSummary(self.frames, (self.last_time or 0.0) - (self.first_time or 0.0), self.meta)

    def abort(self) -> None:
        """Stop and remove what was written (a job that failed half-way leaves no partial output); a
        file this sink never opened is left alone."""
        self._parts = []
        if self._writer is None:
            return
        try:
            self._writer.close()
        except Exception:  # the file goes anyway
            log.exception("%s: closing a partial output", self.path)
        self.path.unlink(missing_ok=True)


def save_motion(path: str | os.PathLike, motion: HandMotion, block: int = 4096) -> None:
    """Write a motion as ``.mcap`` (raw frames channel), ``.csv`` or ``.bvh`` by extension."""
    if len(motion) == 0:
        raise BadRecording(f"{path}: nothing to write (no frames)")
    sink = MotionSink(path, motion.meta, motion.left_hand)
    for a in range(0, len(motion), block):
        b = min(a + block, len(motion))
        sink.write(motion.times[a:b], motion.angles[a:b], None if motion.seq is None else motion.seq[a:b],
                   None if motion.device_time_us is None else motion.device_time_us[a:b])
    sink.close()


def convert_motion(src: str | os.PathLike, dst: str | os.PathLike, *, strict: bool = False,
                   progress: Callable[[float], None] | None = None) -> MotionSummary:
    """Convert between .mcap, .csv and .bvh by extension, chunk by chunk (an MCAP input streams:
    memory does not grow with its length); returns what was written (``meta`` as
    :func:`load_motion` gives it, so ``meta["truncated"]`` marks a recovered input). ``progress`` is
    called with the fraction of the input read after every chunk."""
    src, dst = Path(src), Path(dst)
    _extension(dst)  # fail before reading a large input
    if src.resolve() == dst.resolve():
        raise BadRecording(f"{dst}: the output would overwrite the input")
    with MotionSource(src, strict=strict) as source:
        sink = MotionSink(dst)
        try:
            for chunk in source.chunks():
                if sink.frames == 0:
                    sink.meta, sink.left_hand = source.meta, source.left_hand
                sink.write(chunk.times, chunk.angles, chunk.seq, chunk.device_time_us)
                if progress is not None:
                    progress(source.fraction_read)
            summary = sink.close(source.meta)
        except BaseException:
            sink.abort()
            raise
    summary.meta = source.meta
    return summary
