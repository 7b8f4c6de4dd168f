"""Newline-delimited framing for the text protocols (Senso JSON, OpenGloves alpha), sans-I/O.

Bytes in, complete lines out. A line longer than ``max_line`` bytes is dropped up to its newline and
reported once to ``on_oversize`` (with its first bytes), so memory stays bounded whatever arrives.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")


class LineSplitter:
    def __init__(self, max_line: int, on_oversize: Callable[[bytes], None]) -> None:
        self.max_line = max_line
        self._on_oversize = on_oversize
        self._buf = bytearray()
        self._discarding = False  # inside an oversize line, waiting for its newline

    @property
    def pending(self) -> int:
        """Bytes of a partial line held."""
        return len(self._buf)

    def reset(self) -> None:
        """Forget a partial line (after a reconnect)."""
        self._buf.clear()
        self._discarding = False

    def feed(self, data: bytes | bytearray | memoryview) -> list[bytes]:
        data = bytes(data)
        if self._discarding:
            end = data.find(b"\n")
            if end < 0:
                return []
            self._discarding = False
            data = data[end + 1:]
        self._buf += data
        if b"\n" not in data:
            self._check_oversize()
            return []
        *lines, rest = self._buf.split(b"\n")
        self._buf = bytearray(rest)
        self._check_oversize()
        return lines

    def decode(self, data: bytes | bytearray | memoryview, parse: Callable[[bytes], T | None]) -> list[T]:
        """Each complete line through ``parse``; the lines it refuses (None) are left out."""
        return [item for item in map(parse, self.feed(data)) if item is not None]

    def _check_oversize(self) -> None:
        if len(self._buf) > self.max_line:
            self._on_oversize(bytes(self._buf[:60]))
            self._buf.clear()
            self._discarding = True
