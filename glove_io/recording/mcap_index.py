"""Random access into a finished MCAP recording: the frames at any time, without reading the whole file.

A complete emoglove MCAP file ends with a summary that indexes every chunk (a quarter of a second of
recording each) by the log times of its messages. :class:`RecordingIndex` reads that summary (tens of
milliseconds for ten minutes) and then decodes just the chunks asked for, so a viewer can show the
frame at minute seven of a long take at once, while the whole file is read in the background.

The times it gives are the recording's own (the same :class:`~glove_io.timebase.TimeBase` the full read
uses, carried on from the first chunk as if the frames in between had been lost). For a glove with a
device clock they equal the full read's; for host-stamped sources, and wherever the full read repaired
a time stamp in between, they can differ by a few milliseconds: use the full read for anything exact.
A file without a summary (cut off by a crash) has no index: :meth:`RecordingIndex.open` returns None
and callers read it in order.
"""

from __future__ import annotations

import copy
import logging
import os
from bisect import bisect_right
from io import BytesIO

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Chunk, ChunkIndex
from mcap.stream_reader import StreamReader

from glove_io.errors import BadRecording
from glove_io.recording import mcap_schema as ms
from glove_io.recording.mcap_io import FrameChunk, RecordingReader, _chunk_records

log = logging.getLogger(__name__)


class RecordingIndex:
    """See the module docstring. ``duration_s`` (first to last frame), ``left_hand`` and ``frames``
    (the frame count the summary gives) are known as soon as it is open; ``hands`` lists a two-hand
    file's hands (``hand`` picks the one read, as :class:`RecordingReader` does)."""

    def __init__(self, reader: RecordingReader, chunks: list[ChunkIndex], frames: int) -> None:
        self._reader = reader
        self.hands = list(reader.hands)
        self._chunks = chunks
        self._starts = [c.message_start_time for c in chunks]
        self.frames = frames
        self._cache: dict[int, FrameChunk] = {}
        first = self._decode(0, base=None)
        self._base = copy.deepcopy(reader.timebase)  # the time base as the first chunk leaves it
        self.first_time_s = float(first.times[0])
        self.left_hand = first.left_hand
        last = self.read_chunk(len(chunks) - 1)
        self.duration_s = float(last.times[-1]) - self.first_time_s
        self._first_log_s = chunks[0].message_start_time * 1e-9
        self._cache[0] = first

    @classmethod
    def open(cls, path: str | os.PathLike, hand: str | None = None) -> RecordingIndex | None:
        """The index of a complete recording; None when the file has no usable summary (read it in
        order instead). Raises :class:`BadRecording` for a file that is not an emoglove recording."""
        reader = RecordingReader(path, hand=hand)
        try:
            summary = SeekingReader(reader._file, validate_crcs=True).get_summary()
            metadata = list(SeekingReader(reader._file).iter_metadata()) if summary else []
        except (McapError, OSError, ValueError, EOFError) as exc:
            log.info("%s: no usable summary (%s); it is read in order", path, exc)
            reader.close()
            return None
        if summary is None or not summary.chunk_indexes:
            reader.close()
            return None
        for schema in summary.schemas.values():
            reader._take(schema, 0)
        for channel in summary.channels.values():
            reader._take(channel, 0)
        for record in metadata:  # in file order: the closing copy of a record overrides the first
            reader._take(record, 0)
        if reader._frames_channel is None and reader._hand_frames:
            reader._pick_hand()
        channel = reader._frames_channel
        if channel is None:
            reader.close()
            raise BadRecording(f"{path}: no {ms.FRAMES_TOPIC} channel: not an emoglove recording")
        chunks = sorted((c for c in summary.chunk_indexes if channel in c.message_index_offsets),
                        key=lambda c: c.message_start_time)
        counts = summary.statistics.channel_message_counts if summary.statistics else {}
        if not chunks:
            reader.close()
            return None
        return cls(reader, chunks, int(counts.get(channel, 0)))

    def __len__(self) -> int:
        """How many chunks hold frames."""
        return len(self._chunks)

    def chunk_at(self, t: float) -> int:
        """The chunk holding take time ``t`` (seconds from the first frame), by the log clock."""
        log_ns = (self._first_log_s + max(t, 0.0)) * 1e9
        return min(max(bisect_right(self._starts, log_ns) - 1, 0), len(self._chunks) - 1)

    def frames_at(self, t: float) -> FrameChunk:
        """The frames around take time ``t``: its chunk and the one before (so the frame at or before
        ``t`` is there even when ``t`` falls at a chunk's start)."""
        i = self.chunk_at(t)
        parts = [self.read_chunk(j) for j in (i - 1, i) if j >= 0]
        parts = [p for p in parts if len(p)]
        return FrameChunk(np.concatenate([p.times for p in parts]),
                          np.concatenate([p.angles for p in parts]),
                          np.concatenate([p.seq for p in parts]),
                          np.concatenate([p.device_time_us for p in parts]),
                          np.concatenate([p.host_time_s for p in parts]), self.left_hand)

    def read_chunk(self, i: int) -> FrameChunk:
        cache = self._cache
        if i in cache:
            return cache[i]
        chunk = self._decode(i, base=self._base)
        if len(cache) > 64:  # a scrub over a long take must not keep it all
            cache.clear()
        cache[i] = chunk
        return chunk

    def close(self) -> None:
        self._reader.close()

    def __enter__(self) -> RecordingIndex:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _decode(self, i: int, base) -> FrameChunk:
        index = self._chunks[i]
        reader = self._reader
        reader._file.seek(index.chunk_start_offset)
        data = reader._file.read(index.chunk_length)
        try:
            record = next(StreamReader(BytesIO(data), skip_magic=True, emit_chunks=True).records)
            if not isinstance(record, Chunk):
                raise McapError(f"found {type(record).__name__}")
            inner = _chunk_records(record)
        except (McapError, StopIteration, ValueError) as exc:
            raise BadRecording(f"{reader.path}: the chunk at byte {index.chunk_start_offset} that the "
                               f"summary lists is damaged ({exc})") from None
        channel = reader._frames_channel
        payloads = [r[1] for r in inner if type(r) is tuple and r[0] == channel]
        if base is not None:
            reader.timebase = copy.deepcopy(base)  # each chunk timed on from the first, not the last read
        return reader._decode(payloads, [index.chunk_start_offset] * len(payloads))
