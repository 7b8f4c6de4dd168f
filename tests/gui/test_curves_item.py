"""The plots' curves item: what it draws, at any rate of points."""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg

from gui.curves_item import CurvesItem, peak_reduce


def test_peak_reduction_keeps_each_columns_extremes_and_leaves_short_curves_alone():
    x = np.arange(10_000) / 2000.0  # five seconds of a 2 kHz glove
    y = np.sin(x * 7.0)
    y[4321] = 95.0  # a one-frame spike must survive the reduction
    y[777] = -80.0
    rx, ry = peak_reduce(x, y, 500)
    assert len(rx) == len(ry) == 1000
    assert ry.max() == 95.0 and ry.min() == -80.0
    assert np.all(np.diff(rx) >= 0)
    short_x, short_y = peak_reduce(x[:600], y[:600], 500)
    assert short_x is x[:600] or np.array_equal(short_x, x[:600])
    np.testing.assert_array_equal(short_y, y[:600])


def _plot_with(item: CurvesItem, qtbot) -> pg.PlotWidget:
    plot = pg.PlotWidget(background=(0, 0, 0))
    qtbot.addWidget(plot)
    plot.resize(400, 200)
    plot.disableAutoRange()
    plot.addItem(item)
    plot.show()
    qtbot.waitExposed(plot)
    return plot


def _lit(plot: pg.PlotWidget, colour: tuple[int, int, int]) -> int:
    image = plot.grab().toImage().convertToFormat(pg.QtGui.QImage.Format.Format_RGB888)
    rgb = np.frombuffer(image.constBits(), np.uint8).reshape(image.height(), image.bytesPerLine())
    rgb = rgb[:, : image.width() * 3].reshape(image.height(), image.width(), 3).astype(int)
    return int((np.abs(rgb - np.array(colour)).sum(axis=2) < 40).sum())


def test_curves_are_drawn_in_their_colours_flat_ones_too_and_gaps_are_skipped(qtbot):
    item = CurvesItem([pg.mkPen((255, 0, 0), width=1), pg.mkPen((0, 255, 0), width=1)])
    plot = _plot_with(item, qtbot)
    plot.setRange(xRange=(0, 10), yRange=(-2, 2), padding=0)
    x = np.linspace(0, 10, 200)
    flat = np.full(200, 1.0)
    flat[50:60] = np.nan  # a gap in the data: left out, not drawn as garbage
    item.set_curve(1, x, flat)
    assert len(item.curve_data(1)[0]) == 190 and np.isfinite(item.curve_data(1)[1]).all()
    assert _lit(plot, (0, 255, 0)) > 200  # a horizontal line alone has no height, and is still drawn
    item.set_curve(0, x, np.sin(x))
    assert item.bounds() == (0.0, 10.0, float(np.sin(x).min()), 1.0)
    assert _lit(plot, (255, 0, 0)) > 200
    item.set_curve(1, np.zeros(0), np.zeros(0))
    item.set_curve(0, np.zeros(0), np.zeros(0))
    assert item.bounds() is None
    assert _lit(plot, (255, 0, 0)) == 0 and _lit(plot, (0, 255, 0)) == 0


def test_a_curve_with_more_points_than_pixels_is_reduced_to_the_plots_width(qtbot):
    item = CurvesItem([pg.mkPen((255, 0, 0), width=1)])
    plot = _plot_with(item, qtbot)
    x = np.arange(20_000) / 2000.0
    item.set_curve(0, x, np.cos(x))
    width = int(plot.getPlotItem().getViewBox().width())
    assert 0 < len(item.curve_data(0)[0]) <= 2 * width


def test_zooming_into_a_long_curve_draws_every_point_in_view(qtbot):
    item = CurvesItem([pg.mkPen((255, 0, 0), width=1)])
    plot = _plot_with(item, qtbot)
    x = np.arange(72_000) / 120.0  # ten minutes at 120 Hz
    y = np.sin(x * 3.0)
    plot.setRange(xRange=(0, 600), padding=0)
    item.set_curve(0, x, y)
    assert len(item.curve_data(0)[0]) <= 2 * int(plot.getPlotItem().getViewBox().width())
    plot.setRange(xRange=(300, 302), padding=0)  # two seconds: 240 frames, fewer than the pixels
    drawn_x, drawn_y = item.curve_data(0)
    inside = (x >= 300) & (x <= 302)
    np.testing.assert_array_equal(drawn_x[(drawn_x >= 300) & (drawn_x <= 302)], x[inside])
    np.testing.assert_array_equal(drawn_y[(drawn_x >= 300) & (drawn_x <= 302)], y[inside])
    assert drawn_x[0] < 300 and drawn_x[-1] > 302  # a point beyond each side: the line reaches the edges
    plot.setRange(xRange=(0, 600), padding=0)  # and back out: reduced again
    assert len(item.curve_data(0)[0]) <= 2 * int(plot.getPlotItem().getViewBox().width())


def test_a_long_curve_is_reduced_again_for_a_wider_plot(qtbot):
    item = CurvesItem([pg.mkPen((255, 0, 0), width=1)])
    plot = _plot_with(item, qtbot)
    plot.setRange(xRange=(0, 600), padding=0)
    item.set_curve(0, np.arange(72_000) / 120.0, np.sin(np.arange(72_000) / 40.0))
    narrow = len(item.curve_data(0)[0])
    plot.resize(1200, 200)
    qtbot.waitUntil(lambda: len(item.curve_data(0)[0]) > narrow, timeout=3000)
    assert len(item.curve_data(0)[0]) <= 2 * int(plot.getPlotItem().getViewBox().width())
