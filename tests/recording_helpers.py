"""Shared pieces for tests on takes and damaged recordings: a real MCAP file of a simulated performance,
and the same with one chunk's bytes overwritten."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from mcap.reader import SeekingReader
from mcap.records import ChunkIndex

from glove_io.motion import HandMotion
from glove_io.recording import load_motion, save_motion
from glove_io.synth.stream import perform


def written_take(path: str | Path, seconds: float) -> tuple[HandMotion, np.ndarray]:
    """Write ``seconds`` of a simulated 120 Hz performance (performer 1, seed 3) to the MCAP file
    ``path`` and read it back: the take as read, and its times from zero."""
    motion, _ = perform(seconds, performer=1, seed=3, rate=120.0)
    save_motion(path, motion)
    read = load_motion(path)
    return read, read.times - read.times[0]


def damage_chunk(path: str | Path, where: float = 0.0) -> ChunkIndex:
    """Zero 64 bytes in the middle of one chunk of the MCAP file at ``path`` (the chunk ``where`` of the
    way through its chunks, in file order: 0 the first) and return that chunk's index record. The
    chunk's compressed frames no longer decompress; its summary and every other chunk are intact."""
    path = Path(path)
    with open(path, "rb") as f:
        chunks = sorted(SeekingReader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    chunk = chunks[min(int(where * len(chunks)), len(chunks) - 1)]
    data = bytearray(path.read_bytes())
    middle = chunk.chunk_start_offset + chunk.chunk_length // 2
    data[middle: middle + 64] = bytes(64)
    path.write_bytes(bytes(data))
    return chunk
