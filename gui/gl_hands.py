"""Solid hands, faint skeletons and a floor drawn straight with OpenGL: one shader, one vertex buffer for
every hand's mesh, a handful of calls per hand.

Why not one pyqtgraph item per mesh: its per-item paint looks attribute locations up, converts matrices
through numpy and re-binds every buffer, which in Python costs about a millisecond per item and frame;
six hands with their skeletons and floors then took most of a frame at 60 frames/s on a software
renderer. Here the hands share one index buffer (same topology) and one position and one normal buffer
(each hand at its own offset), so a frame is one upload and a draw call per hand.

The caller owns the GL context: every method here but the constructor runs with it current (in
``initializeGL``/``paintGL``).
"""

from __future__ import annotations

import ctypes
import logging

import numpy as np
from OpenGL import GL
from OpenGL.raw.GL.VERSION.GL_1_1 import glDrawElements as _draw_elements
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

    def begin(self) -> None:
        # Blending only where something is see-through (the ghost, a translucent hand): a software
        # renderer pays for it on every pixel drawn, and the floor and solid hands do not need it.
        GL.glEnable(GL.GL_DEPTH_TEST)
        GL.glDisable(GL.GL_CULL_FACE)
        GL.glDisable(GL.GL_BLEND)
        GL.glBlendFunc(GL.GL_SRC_ALPHA, GL.GL_ONE_MINUS_SRC_ALPHA)

    def draw_floor(self, mvp: QMatrix4x4, colour: tuple[float, float, float, float]) -> None:
        """The floor grid, opaque: pass its colour already blended over the background (it is drawn
        first, on the cleared picture, so that is what blending would have given)."""
        self._draw_lines(self._floor_buffer, 0, len(self._floor), mvp, colour, width=1.0)

    def draw_hand(self, hand: int, mvp: QMatrix4x4, normal_matrix, colour) -> None:
        """Hand number ``hand``'s solid mesh."""
        program = self._mesh
        if colour[3] < 1.0:
            GL.glEnable(GL.GL_BLEND)
        program.bind()
        program.setUniformValue("u_mvp", mvp)
        program.setUniformValue("u_normal", normal_matrix)
        program.setUniformValue("u_colour", QVector4D(*colour))
        stride = self.positions.shape[1] * 3 * 4  # one hand's vertices, in bytes
        for buffer, name in ((self._position_buffer, "a_position"), (self._normal_buffer, "a_normal")):
            location = program.attributeLocation(name)
            buffer.bind()
            program.enableAttributeArray(location)
            program.setAttributeBuffer(location, GL.GL_FLOAT, hand * stride, 3, 0)
            buffer.release()
        self._index_buffer.bind()
        # the raw entry point: PyOpenGL's wrapped glDrawElements converts its pointer argument each call
        # (a quarter of a millisecond); with an index buffer bound the pointer is an offset, 0
        _draw_elements(GL.GL_TRIANGLES, self._faces.size, GL.GL_UNSIGNED_INT, ctypes.c_void_p(0))
        self._index_buffer.release()
        for name in ("a_position", "a_normal"):
            program.disableAttributeArray(name)
        program.release()
        if colour[3] < 1.0:
            GL.glDisable(GL.GL_BLEND)

    def draw_skeleton(self, hand: int, mvp: QMatrix4x4, colour) -> None:
        """Hand number ``hand``'s line skeleton (drawn over what is there, not hidden by it)."""
        GL.glDisable(GL.GL_DEPTH_TEST)
        GL.glEnable(GL.GL_BLEND)
        points = self.lines.shape[1]
        self._draw_lines(self._line_buffer, hand * points * 3 * 4, points, mvp, colour, width=2.0)
        GL.glDisable(GL.GL_BLEND)
        GL.glEnable(GL.GL_DEPTH_TEST)

    def _draw_lines(self, buffer: QOpenGLBuffer, offset: int, count: int, mvp: QMatrix4x4, colour,
                    width: float) -> None:
        program = self._line
        program.bind()
        program.setUniformValue("u_mvp", mvp)
        program.setUniformValue("u_colour", QVector4D(*colour))
        location = program.attributeLocation("a_position")
        buffer.bind()
        program.enableAttributeArray(location)
        program.setAttributeBuffer(location, GL.GL_FLOAT, offset, 3, 0)
        GL.glLineWidth(width)
        GL.glDrawArrays(GL.GL_LINES, 0, count)
        program.disableAttributeArray(location)
        buffer.release()
        program.release()
