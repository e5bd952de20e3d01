"""The headless OpenGL context: EGL (Mesa llvmpipe on a machine without a GPU).

One place creates contexts, so every renderer fails the same way, on one line,
when EGL is missing.
"""

from __future__ import annotations

import ctypes
import os

import _moderngl
import moderngl

from mimika.pipeline.api import StageError, hold_signals_in

# moderngl's C half builds its objects by calling _moderngl.py and does not check the result:
# an exception a signal raised in there crashed the process
hold_signals_in(moderngl, _moderngl)

EGL_LIBRARY_ENV = "MIMIKA_LIBEGL"
"""Path of the libEGL to load instead of the system's (a driver of your choice)."""

GL_VERSION = 330


def create_headless_context(libegl: str | None = None) -> moderngl.Context:
    """A standalone OpenGL 3.3 context without a window, through EGL."""
    libegl = libegl or os.environ.get(EGL_LIBRARY_ENV) or None
    kwargs = {"libegl": libegl} if libegl else {}
    try:
        # moderngl's stub declares the backend settings as one dict; glcontext takes them as keywords
        ctx = moderngl.create_standalone_context(require=GL_VERSION, backend="egl", **kwargs)  # type: ignore[arg-type]
    except Exception as exc:  # glcontext raises plain Exceptions of several kinds
        detail = " ".join(str(exc).split()) or type(exc).__name__
        source = f"'{libegl}'" if libegl else "the system libEGL"
        raise StageError(
            f"no headless OpenGL through EGL ({source}: {detail}); install Mesa's libegl1 "
            f"or set {EGL_LIBRARY_ENV} to a working libEGL.so"
        ) from None
    return ctx


def release_current_egl() -> None:
    """Unbind whatever EGL context this thread has current, so that a window's GLX context
    can be created and detected (GLVND allows one current context per thread). Offscreen
    contexts bind themselves again when they draw."""
    try:
        egl = ctypes.CDLL(os.environ.get(EGL_LIBRARY_ENV) or "libEGL.so.1")
    except OSError:
        return
    egl.eglGetCurrentDisplay.restype = ctypes.c_void_p
    egl.eglMakeCurrent.argtypes = [ctypes.c_void_p] * 4
    display = egl.eglGetCurrentDisplay()
    if display:
        egl.eglMakeCurrent(display, None, None, None)


def max_size(ctx: moderngl.Context) -> int:
    """The largest framebuffer side this context can render."""
    renderbuffer = int(ctx.info.get("GL_MAX_RENDERBUFFER_SIZE", 4096))
    viewport = ctx.info.get("GL_MAX_VIEWPORT_DIMS", (renderbuffer, renderbuffer))
    return min(renderbuffer, int(min(viewport)))
