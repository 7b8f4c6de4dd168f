"""The one progress bar of every long job (tqdm), fit for a terminal and for a log file.

On a terminal it is tqdm's bar redrawn in place. When stderr is not a terminal (a pipe, a log, CI) the
bar becomes plain lines, at most one every ``log_interval_s`` seconds plus the final one, with no ``\\r``
redraws, so logs stay readable.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable
from typing import Any, TextIO

LOG_INTERVAL_S = 10.0


class _Lines:
    """A text stream for tqdm that turns its in-place redraws into whole lines."""

    def __init__(self, stream: TextIO) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        line = text.replace("\r", "").strip()
        if line:
            self._stream.write(line + "\n")
        return len(text)

    def flush(self) -> None:
        self._stream.flush()


def progress_bar(iterable: Iterable | None = None, *, disable: bool = False,
                 log_interval_s: float = LOG_INTERVAL_S, **kwargs: Any):
    """A ``tqdm`` over ``iterable`` (same keywords), in line mode when stderr is not a terminal."""
    from tqdm import tqdm

    stream = sys.stderr
    if not disable and not (hasattr(stream, "isatty") and stream.isatty()):
        kwargs.setdefault("mininterval", log_interval_s)
        kwargs["leave"] = True  # the last line is the summary of what was done
        kwargs["file"] = _Lines(stream)
        kwargs["dynamic_ncols"] = False
        kwargs.setdefault("ncols", 100)
    return tqdm(iterable, disable=disable, **kwargs)
