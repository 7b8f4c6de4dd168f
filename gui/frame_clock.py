"""The window's frame clock: a tick on a fixed grid of times, whatever each tick costs."""

from __future__ import annotations

import time
from collections.abc import Callable

from PySide6.QtCore import QObject, Qt, QTimer


class FrameClock(QObject):
    """Calls ``tick`` every ``interval_s`` on a fixed grid: a single-shot precise timer, armed after each
    tick for the next grid point. A repeating QTimer restarts its interval from a tick that ran late, so
    frames that alternate between cheap and dear (the plots redraw every other one) lose each overrun and
    the rate falls below the grid's; here a late tick is followed at once by the next, and the rate holds
    while the ticks' mean cost is under the interval. More than a frame behind (the window was blocked),
    one tick follows at once and the grid starts again from there, rather than catching up in a burst.
    ``clock`` is the time source (seconds)."""

    def __init__(self, interval_s: float, tick: Callable[[], None], parent: QObject | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        super().__init__(parent)
        self.interval_s = float(interval_s)
        self._tick = tick
        self._clock = clock
        self._due = 0.0
        self._running = False
        self._timer = QTimer(self)
        self._timer.setSingleShot(True)
        self._timer.setTimerType(Qt.TimerType.PreciseTimer)
        self._timer.timeout.connect(self._fire)

    def start(self) -> None:
        now = self._clock()
        self._due = now + self.interval_s
        self._running = True
        self._arm(now)

    def stop(self) -> None:
        self._running = False
        self._timer.stop()

    @property
    def active(self) -> bool:
        return self._timer.isActive()

    def _fire(self) -> None:
        try:
            self._tick()
        finally:  # a tick that raised must not stop the clock (the tick logs its own faults)
            if self._running:  # unless the tick stopped it
                now = self._clock()
                self._due += self.interval_s
                if self._due < now - self.interval_s:
                    self._due = now
                self._arm(now)

    def _arm(self, now: float) -> None:
        self._timer.start(max(0, round((self._due - now) * 1000)))
