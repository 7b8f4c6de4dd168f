"""The 2D fallback hand view, for displays without OpenGL: the skeleton projected orthographically.

Same interface as :class:`gui.hand_view_3d.HandView3D` (``widget``, ``set_pose``, ``set_ghost``,
``set_colour``, ``request_redraw``, ``grab_image``, ``frames_drawn``, ``camera_changed``); two views
are linked by sharing their pan and zoom (:func:`link_cameras`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import QPointF, Qt, Signal
from PySide6.QtGui import QBrush, QColor, QPen, QPolygonF
from PySide6.QtWidgets import QGraphicsPolygonItem, QHBoxLayout, QWidget

from gui.hand_geometry import HAND_CENTRE_MM, HandGeometry
from gui.hand_mesh import PALM_OUTLINE
from gui.paint_timing import PaintTiming

_BONE_WIDTH_PX = 7  # thick, round-capped strokes: a flat-coloured solid hand, not a wire

# A fixed three-quarter view (azimuth, elevation in degrees) so that finger flexion, which moves
# the tips towards the palm (-Y), stays visible in a flat picture.
_AZIMUTH_DEG, _ELEVATION_DEG = -30.0, 15.0


def _projection(azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    """(3, 2) matrix: model mm (x, y, z) -> screen (right, up), orthographic, z up."""
    az, el = np.deg2rad(azimuth_deg), np.deg2rad(elevation_deg)
    right = np.array([np.cos(az), np.sin(az), 0.0])
    towards_viewer = np.array([np.sin(az) * np.cos(el), -np.cos(az) * np.cos(el), np.sin(el)])
    up = np.cross(towards_viewer, right)  # right x up = towards the viewer (right-handed)
    return np.stack([right, up], axis=1)


class HandView2D(PaintTiming, pg.PlotWidget):
    camera_changed = Signal()

    def __init__(self, title: str, colour: tuple[float, float, float, float], parent=None) -> None:
        super().__init__(parent, background=(20, 22, 28))
        self.title = title
        self.widget = self  # what layouts hold (the 3D view's is a window container)
        self._init_paint_timing()
        self.hand = HandGeometry()
        self._project = _projection(_AZIMUTH_DEG, _ELEVATION_DEG).astype(np.float32)
        self._segments_2d = np.zeros((len(self.hand.segments), 2), dtype=np.float32)
        self._joints_2d = np.zeros((len(self.hand.joints), 2), dtype=np.float32)
        self._colour = colour
        self.setAspectLocked(True)
        self.hideAxis("left")
        self.hideAxis("bottom")
        self.setMenuEnabled(False)
        cx, cy = (HAND_CENTRE_MM @ self._project).tolist()
        self.setRange(xRange=(cx - 160, cx + 160), yRange=(cy - 150, cy + 150), padding=0)
        self.bones = pg.PlotDataItem(connect="pairs", pen=self._bone_pen(colour))
        self.joints = pg.ScatterPlotItem(size=_BONE_WIDTH_PX + 2, brush=pg.mkBrush(self._qcolour(colour)),
                                         pen=None)
        self.palm = QGraphicsPolygonItem()
        self.palm.setPen(QPen(Qt.PenStyle.NoPen))
        self.palm.setBrush(QBrush(QColor(*self._qcolour(colour))))
        self.ghost_hand = HandGeometry()
        self._ghost_2d = np.zeros_like(self._segments_2d)
        self.ghost = pg.PlotDataItem(connect="pairs", pen=pg.mkPen((255, 255, 255, 90), width=2))
        self.ghost.setVisible(False)
        self.addItem(self.palm)
        self.addItem(self.bones)
        self.addItem(self.joints)
        self.addItem(self.ghost)
        self.has_pose = False
        self.getViewBox().sigRangeChangedManually.connect(lambda *_: self.camera_changed.emit())
        self.set_pose(np.zeros((len(self.hand.joints), 3)))

    @property
    def colour(self) -> tuple[float, float, float, float]:
        """The colour the hand is drawn in while it has a pose."""
        return self._colour

    @property
    def ghost_shown(self) -> bool:
        return self.ghost.isVisible()

    @staticmethod
    def _qcolour(colour: tuple[float, float, float, float]) -> tuple[int, ...]:
        return tuple(int(round(255 * c)) for c in colour)

    @classmethod
    def _bone_pen(cls, colour: tuple[float, ...]) -> QPen:
        pen = pg.mkPen(cls._qcolour(colour), width=_BONE_WIDTH_PX)
        pen.setCapStyle(Qt.PenCapStyle.RoundCap)
        return pen

    def set_colour(self, colour: tuple[float, float, float, float]) -> None:
        self._colour = colour
        self._paint(colour)

    def _paint(self, colour: tuple[float, ...]) -> None:
        self.bones.setPen(self._bone_pen(colour))
        self.joints.setBrush(pg.mkBrush(self._qcolour(colour)))
        self.palm.setBrush(QBrush(QColor(*self._qcolour(colour))))

    def set_pose(self, angles_deg: np.ndarray | None, left_hand: bool = False) -> None:
        """Show one pose (27, 3) degrees; None leaves the last pose on screen, dimmed."""
        if angles_deg is None:
            if self.has_pose:
                self._paint((0.45, 0.45, 0.45, 1.0))
                self.has_pose = False
            return
        if not self.has_pose:
            self.set_colour(self._colour)
        self.hand.update(angles_deg, left_hand)
        np.matmul(self.hand.segments, self._project, out=self._segments_2d)
        np.matmul(self.hand.joints, self._project, out=self._joints_2d)
        self.bones.setData(self._segments_2d[:, 0], self._segments_2d[:, 1])
        self.joints.setData(pos=self._joints_2d)
        outline = self._joints_2d[PALM_OUTLINE].tolist()
        self.palm.setPolygon(QPolygonF([QPointF(x, y) for x, y in outline]))
        self.has_pose = True

    def set_ghost(self, angles_deg: np.ndarray | None, left_hand: bool = False) -> None:
        """Overlay a second pose faintly (a replayed gesture); None hides it."""
        if angles_deg is None:
            self.ghost.setVisible(False)
            return
        self.ghost_hand.update(angles_deg, left_hand)
        np.matmul(self.ghost_hand.segments, self._project, out=self._ghost_2d)
        self.ghost.setData(self._ghost_2d[:, 0], self._ghost_2d[:, 1])
        self.ghost.setVisible(True)

    def request_redraw(self) -> None:
        self.viewport().update()

    def paint_now(self) -> None:
        """As :meth:`request_redraw`: a synchronous repaint here would paint twice (the scene queues its
        own update for the pose just set), and the 2D view has no renderer to hurry."""
        self.request_redraw()

    def grab_image(self):
        return self.grab().toImage()

    def paintEvent(self, ev) -> None:
        super().paintEvent(ev)
        self._painted()


class HandRow2D(QWidget):
    """Hands side by side, each its own 2D view, pan and zoom linked (the 3D :func:`hand_row`'s fallback)."""

    def __init__(self, hands: Sequence[tuple[str, tuple[float, float, float, float]]], parent=None) -> None:
        super().__init__(parent)
        self.widget = self
        self.hands = [HandView2D(title, colour) for title, colour in hands]
        layout = QHBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        for view in self.hands:
            layout.addWidget(view, 1)
        for a, b in zip(self.hands[:-1], self.hands[1:], strict=True):
            link_cameras(a, b)
        self.camera = self.hands[0]  # what to link another view to: the others follow it

    def set_shown(self, view: HandView2D, shown: bool) -> None:
        view.setVisible(shown)

    def request_redraw(self) -> None:
        for view in self.hands:
            view.request_redraw()

    def paint_now(self) -> None:
        for view in self.hands:
            view.paint_now()

    def set_poses(self, poses, left_hand: bool = False, ghost: np.ndarray | None = None) -> None:
        """One pose for each hand, in order, and one ghost pose over all of them (None: no ghost)."""
        for view, pose in zip(self.hands, poses, strict=False):
            view.set_pose(pose, left_hand)
            view.set_ghost(ghost, left_hand)
            view.request_redraw()


def hand_row(hands: Sequence[tuple[str, tuple[float, float, float, float]]]) -> HandRow2D:
    return HandRow2D(hands)


def link_cameras(a: HandView2D, b: HandView2D) -> None:
    """Pan and zoom either view and the other follows."""
    b.setXLink(a)
    b.setYLink(a)
