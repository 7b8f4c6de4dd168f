"""The 3D hand views: solid, shaded hands (:mod:`gui.hand_mesh`), one or several side by side in one
window (:class:`HandsView3D`, :func:`hand_row`), drawn by :class:`gui.gl_hands.HandsRenderer`.

Buffers are made once; each frame only the hands' vertex data is uploaded (all hands at once). The mesh
brings its own exact normals (no per-frame normal estimation). A faint line skeleton (the "ghost") can be
drawn over the solid hand, to compare an output with its input. Two views can share one camera with
:func:`link_cameras`.

Why a QOpenGLWindow in a window container and not ``GLViewWidget`` (a QOpenGLWidget): once a
QOpenGLWidget is in a window, Qt composes the *whole* window through OpenGL on every repaint; under
a software renderer (Mesa llvmpipe, Xvfb) that cost grows with the window and held a 1400x860 window
to 20-40 frames/s. A native GL child window (pyqtgraph's ``GLViewMixin``, the same camera and items
as ``GLViewWidget``) redraws only itself, and measured about three times faster. Put
:attr:`HandsView3D.widget` in layouts. pyqtgraph caches shader programs per process, so all GL views
must share contexts: set ``Qt.AA_ShareOpenGLContexts`` before the QApplication is made
(``gui.app.make_application`` does).
"""

from __future__ import annotations

import atexit
from collections.abc import Sequence

import numpy as np
import shiboken6
from OpenGL import GL
from pyqtgraph.opengl.GLViewWidget import GLViewMixin
from PySide6.QtCore import QCoreApplication, QEvent, Signal
from PySide6.QtGui import QImage, QVector3D
from PySide6.QtOpenGL import QOpenGLWindow
from PySide6.QtWidgets import QWidget

from glove_io.skeleton import N_JOINTS, forward_kinematics
from gui.gl_hands import Column, HandsRenderer, floor_lines
from gui.hand_geometry import BONES, HAND_CENTRE_MM, HandGeometry
from gui.hand_mesh import N_VERTICES, HandMesh, mesh_vertices
from gui.paint_timing import PaintTiming

_BACKGROUND = (20, 22, 28)
# the floor grid: grey at 160/255 over the background, blended here once (the renderer draws it opaque)
_GRID_COLOUR = (*(((90 * 160 + b * (255 - 160)) / 255) / 255 for b in _BACKGROUND), 1.0)
_IDLE_COLOUR = (0.45, 0.45, 0.45, 1.0)
_GHOST_COLOUR = (1.0, 1.0, 1.0, 0.35)

# Lifetime: the container must be deleted before its window and before the QApplication. Left to
# Python, the window's wrapper can be collected first (deleting the window under a live container),
# and QApplication's destructor then crashes in QWindowContainer (SIGSEGV, seen under pytest-qt).
# So every view and its container stay referenced here until the container is deleted (by its
# parent, or by us at exit, before PySide destroys the QApplication).
_LIVE: list[tuple[HandsView3D, QWidget]] = []


def _keep_alive(view: HandsView3D, container: QWidget) -> None:
    _LIVE[:] = [(v, c) for v, c in _LIVE if shiboken6.isValid(c)]
    _LIVE.append((view, container))


@atexit.register
def _delete_live_containers() -> None:
    for _, container in _LIVE:
        if shiboken6.isValid(container):
            shiboken6.delete(container)
    _LIVE.clear()


class HandScene:
    """One hand in a :class:`HandsView3D`: its solid mesh, its faint ghost skeleton and its colour. It has
    the hand half of the view interface (``set_pose``, ``set_ghost``, ``set_colour``, ``request_redraw``,
    ``grab_image``, ``frames_drawn``), so code that draws one hand does not care how many share its window."""

    def __init__(self, view: HandsView3D, index: int, title: str,
                 colour: tuple[float, float, float, float]) -> None:
        self.view = view
        self.index = index
        self.title = title
        self.hand = HandGeometry()
        # the mesh writes straight into the window's arrays of all hands (uploaded once a frame)
        self.mesh = HandMesh(view.positions[index], view.normals[index])
        self.ghost_hand = HandGeometry()
        self.ghost_shown = False
        self.shown = True
        self.has_pose = False
        self._colour = colour

    @property
    def frames_drawn(self) -> int:
        return self.view.frames_drawn

    @property
    def arrival_to_paint_s(self):
        return self.view.arrival_to_paint_s

    @property
    def widget(self) -> QWidget:
        return self.view.widget

    @property
    def colour(self) -> tuple[float, float, float, float]:
        """The colour the hand is drawn in while it has a pose."""
        return self._colour

    @property
    def drawn_colour(self) -> tuple[float, float, float, float]:
        return self._colour if self.has_pose else _IDLE_COLOUR

    def note_arrival(self, arrival_s: float | None) -> None:
        self.view.note_arrival(arrival_s)

    def set_colour(self, colour: tuple[float, float, float, float]) -> None:
        self._colour = colour
        self.view.update()

    def set_pose(self, angles_deg: np.ndarray | None, left_hand: bool = False) -> None:
        """Show one pose (27, 3) degrees; None leaves the last pose on screen, greyed."""
        if angles_deg is None:
            self.has_pose = False
            return
        self.hand.update(angles_deg, left_hand)
        self.mesh.update_from_joints(self.hand.joints)
        self.has_pose = True
        self.view.poses_changed()

    def set_ghost(self, angles_deg: np.ndarray | None, left_hand: bool = False) -> None:
        """Overlay a second pose faintly (a replayed gesture); None hides it."""
        if angles_deg is None:
            self.ghost_shown = False
            return
        self.ghost_hand.update(angles_deg, left_hand)
        self.view.lines[self.index] = self.ghost_hand.segments
        self.ghost_shown = True
        self.view.poses_changed()

    def request_redraw(self) -> None:
        self.view.update()

    def paint_now(self) -> None:
        self.view.paint_now()

    def grab_image(self) -> QImage:
        """This hand's part of the window's picture."""
        image = self.view.grabFramebuffer()
        x0, x1 = self.view.column_of(self, image.width())
        return image.copy(x0, 0, x1 - x0, image.height())


class HandsView3D(PaintTiming, GLViewMixin, QOpenGLWindow):
    """Hands side by side in one OpenGL window, each in its own column, under one camera (moving it moves
    them all). One window, not one per hand: under a software renderer every window's buffer swap costs
    milliseconds, so five hands in five windows could not be drawn 60 times a second. The drawing itself
    is :class:`gui.gl_hands.HandsRenderer`; pyqtgraph's mixin gives the camera and the mouse.
    ``camera_changed`` fires on orbit, pan or zoom; ``frames_drawn`` counts buffer swaps (pictures put
    on screen)."""

    camera_changed = Signal()

    def __init__(self, hands: Sequence[tuple[str, tuple[float, float, float, float]]]) -> None:
        super().__init__()
        self._init_paint_timing()
        # a frame counts, and its glove-to-screen time is taken, when its picture has been swapped onto
        # the screen (the swap waits for the software renderer: a few ms after paintGL returns)
        self.frameSwapped.connect(self._painted)
        self.widget = QWidget.createWindowContainer(self)
        _keep_alive(self, self.widget)
        self.widget.setMinimumSize(min(200 * len(hands), 480), 200)
        self.widget.setAccessibleName(", ".join(title for title, _ in hands))
        self.setBackgroundColor(_BACKGROUND)
        self.setCameraPosition(
            pos=QVector3D(*HAND_CENTRE_MM), distance=420.0, elevation=16.0, azimuth=-65.0
        )
        self.positions = np.zeros((len(hands), N_VERTICES, 3), np.float32)
        self.normals = np.zeros_like(self.positions)
        self.lines = np.zeros((len(hands), 2 * len(BONES), 3), np.float32)
        self.scenes = [HandScene(self, i, title, colour) for i, (title, colour) in enumerate(hands)]
        self._renderer = HandsRenderer(self.positions, self.normals, HandMesh.faces, self.lines,
                                       floor_lines())
        self._uploaded = False

    @property
    def hands(self) -> list[HandScene]:
        return self.scenes

    @property
    def camera(self) -> HandsView3D:
        """What :func:`link_cameras` links: the window (its hands share its camera)."""
        return self

    def poses_changed(self) -> None:
        self._uploaded = False

    def set_poses(self, poses: Sequence[np.ndarray], left_hand: bool | Sequence[bool] = False,
                  ghost: np.ndarray | None = None) -> None:
        """One pose for each hand, in order, and one ghost pose drawn over all of them (None: no ghost);
        the forward kinematics and meshes of all hands in one pass. ``left_hand``: one for all, or one
        per hand (two gloves). Drawn by the next ``request_redraw`` or ``paint_now``."""
        count = len(poses)
        lefts = np.broadcast_to(np.asarray(left_hand, bool), (count,))
        extra = [] if ghost is None else [ghost]  # the ghost's kinematics in the same pass
        angles = np.stack([np.asarray(p, np.float64).reshape(N_JOINTS, 3) for p in (*poses, *extra)])
        joints = forward_kinematics(angles).astype(np.float32)
        joints[:count][lefts, :, 0] *= -1.0  # a left hand: the right one mirrored (as forward_kinematics)
        if ghost is not None and lefts[0]:
            joints[count:, :, 0] *= -1.0
        ghost_joints, joints = joints[count:], joints[:count]
        mesh_vertices(joints, self.positions[:count], self.normals[:count])
        for scene, j in zip(self.scenes, joints, strict=False):
            scene.hand.set_joints(j)
            scene.mesh.joints[:] = j
            scene.has_pose = True
        for scene in self.scenes[:count]:
            if ghost is None:
                scene.ghost_shown = False
        if ghost is not None:
            for scene in self.scenes[:count]:
                scene.ghost_hand.set_joints(ghost_joints[0])
                self.lines[scene.index] = scene.ghost_hand.segments
                scene.ghost_shown = True
        self.poses_changed()

    def set_shown(self, scene: HandScene, shown: bool) -> None:
        """Show or hide one hand; the shown ones share the width."""
        scene.shown = shown
        self.update()

    def column_of(self, scene: HandScene, width: int) -> tuple[int, int]:
        """Left and right pixel of ``scene``'s column in a picture ``width`` wide."""
        shown = [s for s in self.scenes if s.shown]
        i = shown.index(scene) if scene in shown else 0
        return width * i // max(len(shown), 1), width * (i + 1) // max(len(shown), 1)

    def devicePixelRatioF(self) -> float:  # the QWidget method GLViewMixin calls
        return self.devicePixelRatio()

    def request_redraw(self) -> None:
        self.update()

    def paint_now(self) -> None:
        """Paint and swap now, not after the events already queued. update() alone would paint after
        them (the plots' repaint among them: up to 7 ms under a software renderer), and that wait was
        most of the glove-to-screen tail. A window not on screen is left to update()."""
        if self.isExposed():
            QCoreApplication.sendEvent(self, QEvent(QEvent.Type.UpdateRequest))
        else:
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

    def initializeGL(self) -> None:
        super().initializeGL()
        self._renderer.initialize()
        self._uploaded = False

    def paintGL(self) -> None:
        width, height = self.deviceWidth(), self.deviceHeight()
        GL.glClearColor(*self.opts["bgcolor"])
        GL.glClear(GL.GL_DEPTH_BUFFER_BIT | GL.GL_COLOR_BUFFER_BIT)
        renderer = self._renderer
        if not self._uploaded:
            renderer.upload()
            self._uploaded = True
        view = self.viewMatrix()
        columns, mvps = [], {}
        for scene in self.scenes:
            if not scene.shown:
                continue
            x0, x1 = self.column_of(scene, width)
            viewport = (x0, 0, x1 - x0, height)
            if viewport[2:] not in mvps:  # columns of one size share their projection
                mvps[viewport[2:]] = self.projectionMatrix(viewport, viewport) * view
            columns.append(Column(viewport, mvps[viewport[2:]], scene.index, scene.drawn_colour,
                                  scene.ghost_shown))
        renderer.draw(columns, view.normalMatrix(), _GRID_COLOUR, _GHOST_COLOUR)


class HandView3D(HandsView3D):
    """One hand in a window of its own; the hand interface is its scene's."""

    def __init__(self, title: str, colour: tuple[float, float, float, float]) -> None:
        super().__init__([(title, colour)])
        self.title = title
        scene = self.scenes[0]
        self.hand, self.mesh, self.ghost_hand = scene.hand, scene.mesh, scene.ghost_hand
        self.set_colour, self.set_pose, self.set_ghost = scene.set_colour, scene.set_pose, scene.set_ghost

    @property
    def has_pose(self) -> bool:
        return self.scenes[0].has_pose

    @property
    def ghost_shown(self) -> bool:
        return self.scenes[0].ghost_shown

    @property
    def colour(self) -> tuple[float, float, float, float]:
        return self.scenes[0].colour


def hand_row(hands: Sequence[tuple[str, tuple[float, float, float, float]]]) -> HandsView3D:
    """Hands side by side under one camera: ``.widget`` for layouts, ``.hands`` to draw each."""
    return HandsView3D(hands)


def link_cameras(a: HandsView3D, b: HandsView3D) -> None:
    """Moving either view's camera moves the other's the same way."""

    def follow(src: HandView3D, dst: HandView3D) -> None:
        params = src.cameraParams()
        if params != dst.cameraParams():
            dst.setCameraParams(**params)

    a.camera_changed.connect(lambda: follow(a, b))
    b.camera_changed.connect(lambda: follow(b, a))
