"""Live scrolling plots of chosen joint angles: the input (bright) and the transferred output (dark).

All six curves are one :class:`gui.curves_item.CurvesItem`; each update only replaces their points.
Drawing 30 times a second is kept cheap: time runs relative to "now", so the x axis never changes
(pyqtgraph re-lays-out an axis whenever its range moves); the y range follows the data a few times a
second, not every frame; pens are solid and one pixel wide (Qt's fast path for lines).
"""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import Signal
from PySide6.QtWidgets import QComboBox, QHBoxLayout, QLabel, QVBoxLayout, QWidget

from glove_io.skeleton import CHANNEL_NAMES
from gui.curves_item import CurvesItem

#: What the joint pickers offer: every channel but the fingertips', which have no joint to bend.
PLOTTABLE_CHANNELS: tuple[str, ...] = tuple(c for c in CHANNEL_NAMES if "_tip_" not in c)
DEFAULT_CHANNELS: tuple[str, ...] = ("index_proximal_x", "middle_intermediate_x", "wrist_x")
_CURVE_COLOURS = ((90, 200, 250), (250, 170, 60), (140, 220, 120))
N_CURVES = len(_CURVE_COLOURS)
Y_RANGE_EVERY_N_UPDATES = 15  # ~4 times a second at 60 Hz


def _output_shade(colour: tuple[int, int, int]) -> tuple[int, int, int]:
    """The output curve's colour: the input's, darker, so each pair reads as one channel."""
    return tuple(int(c * 0.6) for c in colour)


class AnglePlots(QWidget):
    """``channels_changed(list)`` fires when the user picks other channels (the window remembers them)."""

    channels_changed = Signal(list)

    def __init__(self, channels: tuple[str, ...] | list[str] = DEFAULT_CHANNELS, window_s: float = 5.0,
                 parent=None) -> None:
        super().__init__(parent)
        self.window_s = window_s
        self.frames_drawn = 0
        self.plot = pg.PlotWidget(background=(20, 22, 28))
        self.plot.setLabel("left", "angle", units="deg")
        self.plot.setLabel("bottom", "time before now", units="s")
        self.plot.showGrid(x=True, y=True, alpha=0.25)
        self.plot.setMouseEnabled(x=False, y=False)
        self.plot.disableAutoRange()
        self.plot.setXRange(-window_s, 0.0, padding=0)
        self.plot.setYRange(-10.0, 60.0, padding=0)
        self._y_range = (-10.0, 60.0)
        self._relative_times = np.zeros(0)
        self.choosers: list[QComboBox] = []
        chooser_row = QHBoxLayout()
        chooser_row.addWidget(QLabel("Plot"))
        # No legend over the curves: each picker is drawn in its curve's colour instead.
        channels = list(channels)[:N_CURVES] + list(DEFAULT_CHANNELS[len(channels):])
        for i, colour in enumerate(_CURVE_COLOURS):
            chooser = QComboBox()
            chooser.addItems(PLOTTABLE_CHANNELS)
            chooser.setCurrentText(channels[i] if channels[i] in PLOTTABLE_CHANNELS else DEFAULT_CHANNELS[i])
            chooser.setStyleSheet(f"QComboBox {{ color: rgb{colour}; font-weight: bold; }}")
            chooser.setToolTip("joint angle to plot: bright curve = input, dark curve = transferred output")
            chooser.currentTextChanged.connect(self._on_chosen)
            self.choosers.append(chooser)
            chooser_row.addWidget(chooser)
        # The outputs first, the inputs over them: between gestures the output is the live pose and
        # hides under it, so the dark output curve shows exactly where the transferred gesture differs.
        self.curves = CurvesItem([pg.mkPen(_output_shade(c), width=1) for c in _CURVE_COLOURS]
                                 + [pg.mkPen(c, width=1) for c in _CURVE_COLOURS])
        self.plot.addItem(self.curves)
        chooser_row.addWidget(QLabel("bright: input   dark: transferred"))
        chooser_row.addStretch(1)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addLayout(chooser_row)
        layout.addWidget(self.plot, 1)
        self._indices = [CHANNEL_NAMES.index(c.currentText()) for c in self.choosers]

    @property
    def channels(self) -> list[str]:
        return [c.currentText() for c in self.choosers]

    def _on_chosen(self, _: str) -> None:
        self._indices = [CHANNEL_NAMES.index(c.currentText()) for c in self.choosers]
        self.channels_changed.emit(self.channels)

    def curve_data(self, kind: str, i: int) -> tuple[np.ndarray, np.ndarray]:
        """What curve ``i`` (0-2, the pickers' order) of ``kind`` ("input" or "output") draws."""
        return self.curves.curve_data(i + (N_CURVES if kind == "input" else 0))

    def update_traces(self, input_trace: tuple[np.ndarray, np.ndarray] | None,
                      output_trace: tuple[np.ndarray, np.ndarray] | None) -> None:
        """Each trace is (times (N,) s, angles (N, 81) deg); x is time relative to the newest input frame."""
        empty = np.zeros(0)
        if input_trace is None or len(input_trace[0]) == 0:
            for i in range(2 * N_CURVES):
                self.curves.set_curve(i, empty, empty)
            return
        now = float(input_trace[0][-1])
        for trace, first in ((output_trace, 0), (input_trace, N_CURVES)):
            if trace is None or len(trace[0]) == 0:
                for i in range(N_CURVES):
                    self.curves.set_curve(first + i, empty, empty)
                continue
            times, values = trace
            relative = times - now
            visible = int(np.searchsorted(relative, -self.window_s))
            for i, channel in enumerate(self._indices):
                self.curves.set_curve(first + i, relative[visible:], values[visible:, channel])
        if self.frames_drawn % Y_RANGE_EVERY_N_UPDATES == 0 and (bounds := self.curves.bounds()) is not None:
            self._follow_y(bounds[2], bounds[3])
        self.frames_drawn += 1

    def _follow_y(self, low: float, high: float) -> None:
        """Widen at once to fit the data; shrink only when it uses well under the shown range."""
        shown_low, shown_high = self._y_range
        span = max(high - low, 10.0)
        fits = shown_low <= low and high <= shown_high
        too_loose = (shown_high - shown_low) > 3 * span
        if fits and not too_loose:
            return
        margin = 0.1 * span
        self._y_range = (low - margin, high + margin)
        self.plot.setYRange(*self._y_range, padding=0)
