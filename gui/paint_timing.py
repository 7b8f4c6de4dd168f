"""Paint counting and glove-to-screen timing, shared by the 3D and 2D hand views."""

from __future__ import annotations

import time
from collections import deque


class PaintTiming:
    """Mixed into a hand view: ``frames_drawn`` counts pictures put on screen; ``arrival_to_paint_s``
    holds, per shown frame, the seconds from its arrival on the host (monotonic clock) to the picture
    that showed it (the 3D view: its buffer swap; the 2D view: the end of its paint)."""

    def _init_paint_timing(self) -> None:
        self.frames_drawn = 0
        self.arrival_to_paint_s: deque[float] = deque(maxlen=4096)
        self._arrival: float | None = None

    def note_arrival(self, arrival_s: float | None) -> None:
        """The pose just set is the frame that arrived at ``arrival_s``; the next picture put on screen
        measures it."""
        if arrival_s is not None and self._arrival is None:
            self._arrival = arrival_s

    def _painted(self) -> None:
        self.frames_drawn += 1
        if self._arrival is not None:
            self.arrival_to_paint_s.append(time.monotonic() - self._arrival)
            self._arrival = None
