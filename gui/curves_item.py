"""Several joint-angle curves in one plot item, drawn in one paint call.

Why not a pyqtgraph ``PlotDataItem`` per curve: each one's update and paint run through a dozen Python
methods (bounds, finite checks, display datasets), about a millisecond per curve and frame; six live
curves then took a third of a 60 Hz frame. Here setting a curve is one numpy pass into a ``QPolygonF``
and painting is one ``drawPolyline`` per curve.

A curve with more points than two per pixel column is reduced to each column's lowest and highest
value (the curve looks the same; a 2 kHz glove or a ten-minute take costs what a short 120 Hz trace
does). Points outside the view are not drawn; points that are not finite are left out (the line joins
their neighbours). The plot's range is its owner's to set (:meth:`bounds` gives the data's).
"""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import QRectF
from PySide6.QtGui import QPainter, QPen, QPolygonF

_DEFAULT_COLUMNS = 1200  # before the item is in a view with a width


def peak_reduce(x: np.ndarray, y: np.ndarray, columns: int) -> tuple[np.ndarray, np.ndarray]:
    """``(x, y)`` as at most ``2 * columns`` points: each of ``columns`` equal runs of points becomes its
    first x with its lowest and then its highest y (a run's extremes are what a pixel column shows)."""
    n = len(x)
    if n <= 2 * columns:
        return x, y
    starts = np.linspace(0, n, columns, endpoint=False).astype(np.intp)
    low, high = np.minimum.reduceat(y, starts), np.maximum.reduceat(y, starts)
    return np.repeat(x[starts], 2), np.column_stack([low, high]).ravel()


class CurvesItem(pg.GraphicsObject):
    """``len(pens)`` curves; :meth:`set_curve` gives curve ``i`` its points, :meth:`curve_data` returns
    what is drawn. Curves are drawn in order (the last on top). Only the part in view is drawn, reduced
    to the view's pixel columns, and drawn again from all the points when the view moves (a zoom into a
    ten-minute take shows every frame there)."""

    def __init__(self, pens: list[QPen]) -> None:
        super().__init__()
        self.pens = list(pens)
        empty = (np.zeros(0), np.zeros(0))
        self._full: list[tuple[np.ndarray, np.ndarray]] = [empty] * len(pens)
        self._drawn: list[tuple[np.ndarray, np.ndarray]] = [empty] * len(pens)
        self._polygons: list[QPolygonF | None] = [None] * len(pens)
        self._extents: list[tuple[float, float, float, float] | None] = [None] * len(pens)
        self._rect = QRectF()
        self._drawn_columns = 0  # the view's width the curves were last reduced for

    def set_curve(self, i: int, x: np.ndarray, y: np.ndarray) -> None:
        """Curve ``i``'s points (x ascending); empty arrays clear it. Redrawn at the next paint."""
        x, y = np.asarray(x, float), np.asarray(y, float)
        finite = np.isfinite(x) & np.isfinite(y)
        if not finite.all():
            x, y = x[finite], y[finite]
        self._full[i] = (x, y)
        self._extents[i] = (float(x[0]), float(x[-1]), float(y.min()), float(y.max())) if len(x) else None
        self._draw_from_full(i, self._view_x())
        rect = self._drawn_rect()
        if rect != self._rect:
            self.prepareGeometryChange()  # Qt's index of what is where must hear of a new extent
            self._rect = rect
        self.update()

    def curve_data(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Curve ``i``'s points as drawn (those in view, reduced where more than the plot's pixels)."""
        return self._drawn[i]

    def bounds(self) -> tuple[float, float, float, float] | None:
        """(x low, x high, y low, y high) over every curve; None when all are empty."""
        extents = [e for e in self._extents if e is not None]
        if not extents:
            return None
        lows = np.min(extents, axis=0)
        highs = np.max(extents, axis=0)
        return float(lows[0]), float(highs[1]), float(lows[2]), float(highs[3])

    def _draw_from_full(self, i: int, view_x: tuple[float, float] | None) -> None:
        x, y = self._full[i]
        if view_x is not None and len(x) > 2:  # what is in view, and one point beyond each side
            first = max(int(np.searchsorted(x, view_x[0])) - 1, 0)
            last = int(np.searchsorted(x, view_x[1], side="right")) + 1
            x, y = x[first:last], y[first:last]
        self._drawn_columns = self._columns()
        x, y = peak_reduce(x, y, self._drawn_columns)
        self._drawn[i] = (x, y)
        self._polygons[i] = pg.functions.arrayToQPolygonF(x, y) if len(x) > 1 else None

    def viewRangeChanged(self) -> None:  # noqa: N802 (pyqtgraph's hook)
        """The view moved: curves drawn from part of their points are drawn again for the new view."""
        self._redraw_for_view()

    def viewTransformChanged(self) -> None:  # noqa: N802 (pyqtgraph's hook: also on a resize)
        """The plot was resized: reduced to the old width, a long curve would look coarse when wider."""
        if self._columns() != self._drawn_columns:
            self._redraw_for_view()

    def _redraw_for_view(self) -> None:
        view_x, columns = self._view_x(), self._columns()
        changed = False
        for i, (x, _) in enumerate(self._full):
            # cut to the old view or reduced for it, or now longer than the view is wide
            if len(self._drawn[i][0]) != len(x) or len(x) > 2 * columns:
                self._draw_from_full(i, view_x)
                changed = True
        self._drawn_columns = columns
        if changed:
            self.update()

    def _view_x(self) -> tuple[float, float] | None:
        view = self.getViewBox()
        if view is None or not hasattr(view, "viewRange"):
            return None
        low, high = view.viewRange()[0]
        return float(low), float(high)

    def _drawn_rect(self) -> QRectF:
        """The data's extent and two pixels more each way: a one-pixel pen reaches past its points, and a
        flat curve (no height) would otherwise be culled as empty."""
        bounds = self.bounds()
        if bounds is None:
            return QRectF()
        view = self.getViewBox()
        pad_x, pad_y = view.viewPixelSize() if view is not None else (0.0, 0.0)
        pad_x, pad_y = 2 * pad_x or 1e-3, 2 * pad_y or 1e-3
        return QRectF(bounds[0] - pad_x, bounds[2] - pad_y, bounds[1] - bounds[0] + 2 * pad_x,
                      bounds[3] - bounds[2] + 2 * pad_y)

    def _columns(self) -> int:
        view = self.getViewBox()
        width = int(view.width()) if view is not None else 0
        return width if width > 0 else _DEFAULT_COLUMNS

    def boundingRect(self) -> QRectF:  # noqa: N802 (Qt's name)
        return QRectF(self._rect)

    def paint(self, painter: QPainter, *args) -> None:
        for pen, polygon in zip(self.pens, self._polygons, strict=True):
            if polygon is not None:
                painter.setPen(pen)
                painter.drawPolyline(polygon)
