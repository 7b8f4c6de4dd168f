"""Progress of a long job on a worker thread, as status-line text."""

from __future__ import annotations

import time
from collections.abc import Callable

EVERY_S = 0.25  # often enough to see it move, rarely enough not to flood the event queue


def progress_messages(say: Callable[[str], None], label: str) -> Callable[[float], None]:
    """A ``progress(fraction)`` callback that calls ``say("<label> ... 43 %")`` at most every
    :data:`EVERY_S` seconds. It runs on the worker, so ``say`` must be safe there: a Qt signal's
    ``emit`` (delivered queued to the window's thread)."""
    last = [0.0]

    def progress(fraction: float) -> None:
        now = time.monotonic()
        if now - last[0] >= EVERY_S or fraction >= 1.0:
            last[0] = now
            say(f"{label} ... {100 * min(max(fraction, 0.0), 1.0):.0f} %")

    return progress
