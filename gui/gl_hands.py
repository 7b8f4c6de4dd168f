"""Solid hands, faint skeletons and a floor drawn straight with OpenGL: one shader, one vertex buffer for
every hand's mesh, a handful of calls per hand.

Why not one pyqtgraph item per mesh: its per-item paint looks attribute locations up, converts matrices
through numpy and re-binds every buffer, which in Python costs about a millisecond per item and frame;
six hands with their skeletons and floors then took most of a frame at 60 frames/s on a software
renderer. Here the hands share one index buffer (same topology) and one position and one normal buffer
(each hand at its own offset), so a frame is one upload and a draw call per hand.

The caller owns the GL context: every method here but the constructor runs with it current (in
``initializeGL``/``paintGL``). A frame is one :meth:`HandsRenderer.draw` of the hands' columns.
"""

from __future__ import annotations

import ctypes
import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from OpenGL import GL
from OpenGL.raw.GL.VERSION import GL_1_1 as _gl  # unwrapped calls: PyOpenGL's wrappers cost per call
from PySide6.QtGui import QMatrix4x4, QVector4D
from PySide6.QtOpenGL import QOpenGLBuffer, QOpenGLShader, QOpenGLShaderProgram

log = logging.getLogger(__name__)

_MESH_VERTEX = """
#version 120
uniform mat4 u_mvp;
uniform mat3 u_normal;
attribute vec3 a_position;
attribute vec3 a_normal;
varying vec3 v_normal;
void main() {
    v_normal = normalize(u_normal * a_normal);
    gl_Position = u_mvp * vec4(a_position, 1.0);
}
"""
# A key light from above the camera's left plus a little ambient: bones read as round.
_MESH_FRAGMENT = """
#version 120
uniform vec4 u_colour;
varying vec3 v_normal;
void main() {
    vec3 n = normalize(v_normal);
    float key = max(dot(n, normalize(vec3(-0.4, 0.6, 0.7))), 0.0);
    float fill = max(dot(n, normalize(vec3(0.5, -0.2, 0.4))), 0.0);
    gl_FragColor = vec4(u_colour.rgb * (0.22 + 0.68 * key + 0.18 * fill), u_colour.a);
}
"""
_LINE_VERTEX = """
#version 120
uniform mat4 u_mvp;
attribute vec3 a_position;
void main() { gl_Position = u_mvp * vec4(a_position, 1.0); }
"""
_LINE_FRAGMENT = """
#version 120
uniform vec4 u_colour;
void main() { gl_FragColor = u_colour; }
"""


def floor_lines(size_mm: float = 500.0, spacing_mm: float = 25.0) -> np.ndarray:
    """Line end points (2n, 3) float32 of a square grid in the z = 0 plane (the elbow's), centred."""
    ticks = np.arange(-size_mm / 2, size_mm / 2 + 1e-6, spacing_mm, dtype=np.float32)
    half = np.float32(size_mm / 2)
    lines = []
    for t in ticks:
        lines += [(t, -half, 0.0), (t, half, 0.0), (-half, t, 0.0), (half, t, 0.0)]
    return np.array(lines, np.float32)


def _program(vertex: str, fragment: str) -> QOpenGLShaderProgram:
    program = QOpenGLShaderProgram()
    ok = (program.addShaderFromSourceCode(QOpenGLShader.ShaderTypeBit.Vertex, vertex)
          and program.addShaderFromSourceCode(QOpenGLShader.ShaderTypeBit.Fragment, fragment)
          and program.link())
    if not ok:
        raise RuntimeError(f"hand shaders did not build: {program.log().strip()}")
    return program


def _buffer(kind: QOpenGLBuffer.Type, data: np.ndarray, dynamic: bool) -> QOpenGLBuffer:
    buffer = QOpenGLBuffer(kind)
    buffer.create()
    buffer.setUsagePattern(QOpenGLBuffer.UsagePattern.DynamicDraw if dynamic
                           else QOpenGLBuffer.UsagePattern.StaticDraw)
    buffer.bind()
    buffer.allocate(data.tobytes(), data.nbytes)
    buffer.release()
    return buffer


@dataclass(frozen=True)
class Column:
    """One hand's part of the picture: its viewport (x, y, width, height) pixels, its model-view-
    projection matrix, which hand (its vertices' row), its colour, and whether its ghost is drawn."""

    viewport: tuple[int, int, int, int]
    mvp: QMatrix4x4
    hand: int
    colour: tuple[float, float, float, float]
    ghost: bool = False


class HandsRenderer:
    """Draws ``positions``/``normals`` (hands, vertices, 3) float32 with the shared ``faces``, and
    ``lines`` (hands, points, 3) float32 skeletons; the arrays are the caller's, read at each upload."""

    def __init__(self, positions: np.ndarray, normals: np.ndarray, faces: np.ndarray,
                 lines: np.ndarray, floor: np.ndarray) -> None:
        self.positions, self.normals, self.lines = positions, normals, lines
        self._faces = np.ascontiguousarray(faces, np.uint32)
        self._floor = np.ascontiguousarray(floor, np.float32)
        self._ready = False

    def initialize(self) -> None:
        self._mesh = _program(_MESH_VERTEX, _MESH_FRAGMENT)
        self._line = _program(_LINE_VERTEX, _LINE_FRAGMENT)
        self._position_buffer = _buffer(QOpenGLBuffer.Type.VertexBuffer, self.positions, dynamic=True)
        self._normal_buffer = _buffer(QOpenGLBuffer.Type.VertexBuffer, self.normals, dynamic=True)
        self._line_buffer = _buffer(QOpenGLBuffer.Type.VertexBuffer, self.lines, dynamic=True)
        self._index_buffer = _buffer(QOpenGLBuffer.Type.IndexBuffer, self._faces, dynamic=False)
        self._floor_buffer = _buffer(QOpenGLBuffer.Type.VertexBuffer, self._floor, dynamic=False)
        self._mesh_position = self._mesh.attributeLocation("a_position")
        self._mesh_normal = self._mesh.attributeLocation("a_normal")
        self._line_position = self._line.attributeLocation("a_position")
        self._ready = True

    @property
    def ready(self) -> bool:
        return self._ready

    def upload(self) -> None:
        """Send the current poses (all hands at once)."""
        for buffer, data in ((self._position_buffer, self.positions), (self._normal_buffer, self.normals),
                             (self._line_buffer, self.lines)):
            buffer.bind()
            buffer.write(0, data.tobytes(), data.nbytes)
            buffer.release()

    def draw(self, columns: Sequence[Column], normal_matrix, floor_colour, ghost_colour) -> None:
        """One frame: each column's floor, then each column's solid hand, then the ghosts, each pass with
        its program and buffers bound once (per hand only the viewport, the uniforms and an offset
        change). ``floor_colour`` must be opaque: blended over the background already (the floor is
        drawn first, on the cleared picture, so that is what blending would have given).

        Blending only where something is see-through (the ghosts, a translucent hand): a software
        renderer pays for it on every pixel drawn, and the floor and solid hands do not need it."""
        _gl.glEnable(GL.GL_DEPTH_TEST)
        _gl.glDisable(GL.GL_CULL_FACE)
        _gl.glDisable(GL.GL_BLEND)
        _gl.glBlendFunc(GL.GL_SRC_ALPHA, GL.GL_ONE_MINUS_SRC_ALPHA)
        line, mesh = self._line, self._mesh
        # the floors
        line.bind()
        line.setUniformValue("u_colour", QVector4D(*floor_colour))
        self._floor_buffer.bind()
        line.enableAttributeArray(self._line_position)
        line.setAttributeBuffer(self._line_position, GL.GL_FLOAT, 0, 3, 0)
        _gl.glLineWidth(1.0)
        for column in columns:
            _gl.glViewport(*column.viewport)
            line.setUniformValue("u_mvp", column.mvp)
            _gl.glDrawArrays(GL.GL_LINES, 0, len(self._floor))
        line.disableAttributeArray(self._line_position)  # attribute arrays are shared by the programs
        self._floor_buffer.release()
        # the hands: one shared index buffer, each hand's vertices at its own offset
        mesh.bind()
        mesh.setUniformValue("u_normal", normal_matrix)
        mesh.enableAttributeArray(self._mesh_position)
        mesh.enableAttributeArray(self._mesh_normal)
        self._index_buffer.bind()
        stride = self.positions.shape[1] * 3 * 4  # one hand's vertices, in bytes
        for column in columns:
            _gl.glViewport(*column.viewport)
            mesh.setUniformValue("u_mvp", column.mvp)
            mesh.setUniformValue("u_colour", QVector4D(*column.colour))
            see_through = column.colour[3] < 1.0
            if see_through:
                _gl.glEnable(GL.GL_BLEND)
            for buffer, location in ((self._position_buffer, self._mesh_position),
                                     (self._normal_buffer, self._mesh_normal)):
                buffer.bind()
                mesh.setAttributeBuffer(location, GL.GL_FLOAT, column.hand * stride, 3, 0)
            # the raw entry point: PyOpenGL's wrapped glDrawElements converts its pointer argument each
            # call (a quarter of a millisecond); with an index buffer bound the pointer is an offset, 0
            _gl.glDrawElements(GL.GL_TRIANGLES, self._faces.size, GL.GL_UNSIGNED_INT, ctypes.c_void_p(0))
            if see_through:
                _gl.glDisable(GL.GL_BLEND)
        self._index_buffer.release()
        self._normal_buffer.release()
        mesh.disableAttributeArray(self._mesh_position)
        mesh.disableAttributeArray(self._mesh_normal)
        # the ghosts: over what is there, not hidden by it
        ghosts = [c for c in columns if c.ghost]
        if ghosts:
            _gl.glDisable(GL.GL_DEPTH_TEST)
            _gl.glEnable(GL.GL_BLEND)
            line.bind()
            line.setUniformValue("u_colour", QVector4D(*ghost_colour))
            self._line_buffer.bind()
            line.enableAttributeArray(self._line_position)
            _gl.glLineWidth(2.0)
            points = self.lines.shape[1]
            for column in ghosts:
                _gl.glViewport(*column.viewport)
                line.setUniformValue("u_mvp", column.mvp)
                line.setAttributeBuffer(self._line_position, GL.GL_FLOAT, column.hand * points * 3 * 4, 3, 0)
                _gl.glDrawArrays(GL.GL_LINES, 0, points)
            line.disableAttributeArray(self._line_position)
            self._line_buffer.release()
            _gl.glDisable(GL.GL_BLEND)
            _gl.glEnable(GL.GL_DEPTH_TEST)
        line.release()
