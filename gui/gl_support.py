"""Whether this display can give us an OpenGL context (the 3D views need one; else the 2D fallback).

``QT_QPA_PLATFORM=offscreen`` and some remote displays have no OpenGL at all; there
``QOpenGLWidget`` fails late and noisily, so we ask Qt up front by creating a context and making it
current on an offscreen surface.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import cache

_NO_WINDOW_PLATFORMS = ("offscreen", "minimal", "vnc")


@dataclass(frozen=True)
class GLSupport:
    available: bool
    reason: str  # the renderer when available, else why not


@cache
def opengl_support() -> GLSupport:
    """:func:`probe_opengl`, once per process."""
    return probe_opengl()


def probe_opengl() -> GLSupport:
    """Try to create and make current an OpenGL context (needs a QGuiApplication).

    ``EMOGLOVE_NO_GL=1`` forces the answer "no" (to try the 2D fallback on a GL desktop).
    """
    from PySide6.QtGui import QGuiApplication, QOffscreenSurface, QOpenGLContext

    if os.environ.get("EMOGLOVE_NO_GL") == "1":
        return GLSupport(False, "OpenGL disabled by EMOGLOVE_NO_GL=1")
    app = QGuiApplication.instance()
    if app is None:
        return GLSupport(False, "no QGuiApplication yet")
    platform = QGuiApplication.platformName()
    if platform in _NO_WINDOW_PLATFORMS:
        # A context can be made there, but a GL window shows nothing: the views would stay empty.
        return GLSupport(False, f"the {platform!r} platform shows no OpenGL windows")
    context = QOpenGLContext()
    if not context.create():
        return GLSupport(False, f"no OpenGL context on the {platform!r} platform")
    surface = QOffscreenSurface()
    surface.setFormat(context.format())
    surface.create()
    if not surface.isValid() or not context.makeCurrent(surface):
        return GLSupport(False, f"OpenGL context cannot be made current on the {platform!r} platform")
    try:
        from OpenGL import GL  # PyOpenGL: pyqtgraph.opengl needs it anyway

        renderer = GL.glGetString(GL.GL_RENDERER)
    except ImportError:
        return GLSupport(False, "PyOpenGL is not installed")
    finally:
        context.doneCurrent()
    if not renderer:
        return GLSupport(False, f"OpenGL context on {platform!r} reports no renderer")
    return GLSupport(True, renderer.decode(errors="replace"))
