"""The 3D hand view: pyqtgraph.opengl drawing a solid, shaded hand (:mod:`gui.hand_mesh`).

Items are made once; each frame only their vertex data is replaced (no new items per frame). The mesh
brings its own exact normals (pyqtgraph's estimate loops over vertices in Python, milliseconds a pose).
A faint line skeleton (the "ghost") can be drawn over the solid hand, to compare an output with its
input. Two views can share one camera with :func:`link_cameras`.

Why a QOpenGLWindow in a window container and not ``GLViewWidget`` (a QOpenGLWidget): once a
QOpenGLWidget is in a window, Qt composes the *whole* window through OpenGL on every repaint; under
a software renderer (Mesa llvmpipe, Xvfb) that cost grows with the window and held a 1400x860 window
to 20-40 frames/s. A native GL child window (pyqtgraph's ``GLViewMixin``, the same camera and items
as ``GLViewWidget``) redraws only itself, and measured about three times faster. Put
:attr:`HandView3D.widget` in layouts. pyqtgraph caches shader programs per process, so all GL views
must share contexts: set ``Qt.AA_ShareOpenGLContexts`` before the QApplication is made
(``gui.app.make_application`` does).
"""

from __future__ import annotations

import atexit

import numpy as np
import pyqtgraph.opengl as gl
import shiboken6
from pyqtgraph.opengl.GLViewWidget import GLViewMixin
from PySide6.QtCore import Signal
from PySide6.QtGui import QImage, QVector3D
from PySide6.QtOpenGL import QOpenGLWindow
from PySide6.QtWidgets import QWidget

from gui.hand_geometry import HAND_CENTRE_MM, HandGeometry
from gui.hand_mesh import HandMesh
from gui.paint_timing import PaintTiming

_GRID_COLOUR = (90, 90, 90, 160)
_IDLE_COLOUR = (0.45, 0.45, 0.45, 1.0)
_GHOST_COLOUR = (1.0, 1.0, 1.0, 0.35)

# Lifetime: the container must be deleted before its window and before the QApplication. Left to
# Python, the window's wrapper can be collected first (deleting the window under a live container),
# and QApplication's destructor then crashes in QWindowContainer (SIGSEGV, seen under pytest-qt).
# So every view and its container stay referenced here until the container is deleted (by its
# parent, or by us at exit, before PySide destroys the QApplication).
_LIVE: list[tuple[HandView3D, QWidget]] = []


class PoseMeshData(gl.MeshData):
    """Mesh data whose vertices and normals are rewritten every pose (:class:`HandMesh` keeps both)."""

    def __init__(self, mesh: HandMesh) -> None:
        super().__init__(vertexes=mesh.vertices, faces=mesh.faces)
        self._mesh = mesh

    def refresh(self) -> None:
        self.setVertexes(self._mesh.vertices)

    def vertexNormals(self, indexed=None):  # noqa: N802 (pyqtgraph's name)
        normals = self._mesh.normals
        return normals if indexed is None else normals[self._mesh.faces]


def _keep_alive(view: HandView3D, container: QWidget) -> None:
    _LIVE[:] = [(v, c) for v, c in _LIVE if shiboken6.isValid(c)]
    _LIVE.append((view, container))


@atexit.register
def _delete_live_containers() -> None:
    for _, container in _LIVE:
        if shiboken6.isValid(container):
            shiboken6.delete(container)
    _LIVE.clear()


class HandView3D(PaintTiming, GLViewMixin, QOpenGLWindow):
    """One hand. ``camera_changed`` fires on orbit, pan or zoom; ``frames_drawn`` counts paints."""

    camera_changed = Signal()

    def __init__(self, title: str, colour: tuple[float, float, float, float]) -> None:
        super().__init__()
        self.title = title
        self._init_paint_timing()
        self.hand = HandGeometry()
        self.widget = QWidget.createWindowContainer(self)
        _keep_alive(self, self.widget)
        self.widget.setMinimumSize(200, 200)
        self.widget.setAccessibleName(title)
        self.setBackgroundColor((20, 22, 28))
        self.setCameraPosition(
            pos=QVector3D(*HAND_CENTRE_MM), distance=420.0, elevation=16.0, azimuth=-65.0
        )
        grid = gl.GLGridItem(color=_GRID_COLOUR)
        grid.setSize(500, 500)
        grid.setSpacing(25, 25)  # a floor at the elbow, for depth
        self.addItem(grid)
        self.mesh = HandMesh()
        self._mesh_data = PoseMeshData(self.mesh)
        self.solid = gl.GLMeshItem(meshdata=self._mesh_data, smooth=True, shader="shaded",
                                   color=colour, glOptions="opaque")
        # A second, faint skeleton: the recorded gesture replayed for comparison (hidden otherwise).
        self.ghost_hand = HandGeometry()
        self.ghost = gl.GLLinePlotItem(pos=self.ghost_hand.segments, mode="lines", width=2.0,
                                       color=_GHOST_COLOUR, antialias=True)
        self.ghost.setVisible(False)
        self.addItem(self.solid)
        self.addItem(self.ghost)
        self.has_pose = False
        self._colour = colour

    def devicePixelRatioF(self) -> float:  # the QWidget method GLViewMixin calls
        return self.devicePixelRatio()

    def set_colour(self, colour: tuple[float, float, float, float]) -> None:
        self._colour = colour
        if self.has_pose:
            self.solid.setColor(colour)

    def set_pose(self, angles_deg: np.ndarray | None, left_hand: bool = False) -> None:
        """Show one pose (27, 3) degrees; None leaves the last pose on screen, greyed."""
        if angles_deg is None:
            if self.has_pose:
                self.solid.setColor(_IDLE_COLOUR)
                self.has_pose = False
            return
        self.hand.update(angles_deg, left_hand)
        self.mesh.update_from_joints(self.hand.joints)
        self._mesh_data.refresh()
        self.solid.meshDataChanged()
        if not self.has_pose:
            self.solid.setColor(self._colour)
        self.has_pose = True

    def set_ghost(self, angles_deg: np.ndarray | None, left_hand: bool = False) -> None:
        """Overlay a second pose faintly (a replayed gesture); None hides it."""
        if angles_deg is None:
            self.ghost.setVisible(False)
            return
        self.ghost_hand.update(angles_deg, left_hand)
        self.ghost.setData(pos=self.ghost_hand.segments)
        self.ghost.setVisible(True)

    def request_redraw(self) -> None:
        self.update()

    def grab_image(self) -> QImage:
        return self.grabFramebuffer()

    # Camera moves by the user: let a linked view follow.
    def orbit(self, azim: float, elev: float) -> None:
        super().orbit(azim, elev)
        self.camera_changed.emit()

    def pan(self, dx: float, dy: float, dz: float, relative: str = "global") -> None:
        super().pan(dx, dy, dz, relative)
        self.camera_changed.emit()

    def wheelEvent(self, ev) -> None:
        super().wheelEvent(ev)
        self.camera_changed.emit()

    def paintGL(self) -> None:
        super().paintGL()
        self._painted()


def link_cameras(a: HandView3D, b: HandView3D) -> None:
    """Moving either view's camera moves the other's the same way."""

    def follow(src: HandView3D, dst: HandView3D) -> None:
        params = src.cameraParams()
        if params != dst.cameraParams():
            dst.setCameraParams(**params)

    a.camera_changed.connect(lambda: follow(a, b))
    b.camera_changed.connect(lambda: follow(b, a))
