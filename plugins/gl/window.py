"""`window`: a real, resizable window through moderngl-window (pyglet), for live playback.

The live driver calls draw(mesh, t) in its loop; the swap is where the frame becomes
visible, so `last_swap_time` (time.monotonic() right after it) is what a sync log
compares with the audio clock.

With `overlap` (the default) a frame is swapped onto the screen at the start of the next
draw, not at the end of its own: on a software rasterizer (llvmpipe) the swap waits for
every pixel, and this way the rasterizer's threads draw the frame while the live loop
sleeps until the next one is due and poses it, instead of the loop waiting for them. A
frame then shows one draw later (`swap_lag`), which the live loop's measured compensation
poses ahead for, as it does for the swap's own time (a fixed `live.compensation` must
include that period).
"""

from __future__ import annotations

import os
import time
import warnings

import moderngl
import numpy as np
from pydantic import Field

from mimika.pipeline.api import Mesh, Renderer, Scene, StageError

from .camera import ViewConfig
from .context import release_current_egl
from .offscreen import gl_flush
from .scene import GLScene
from .targets import MsaaTarget, effective_samples


class WindowRenderer(Renderer["WindowRenderer.Config"]):
    class Config(ViewConfig):
        fps: float = Field(60.0, ge=1.0, le=1000.0)
        """The display rate the live driver aims at (vsync decides the real one)."""
        title: str = "Mimika"
        vsync: bool = True
        resizable: bool = True
        fullscreen: bool = False
        backend: str = "pyglet"
        """moderngl-window backend (pyglet, glfw, sdl2, ...), if installed."""
        overlap: bool = True
        """Swap each frame at the start of the next draw, so that rasterizing it overlaps the
        wait for the next frame and its pose (see the module's docstring)."""

    should_close: bool = False
    last_swap_time: float = 0.0
    swap_lag: int = 0
    """How many draws later than its own a frame's swap comes (1 with `overlap`): the swap
    `last_swap_time` gives after a draw showed the frame drawn that many draws before."""

    def open(self, scene: Scene) -> None:
        config: WindowRenderer.Config = self.config
        self.window = _create_window(config)
        self.ctx: moderngl.Context = self.window.ctx
        self.window.resize_func = self._resized
        self.window.close_func = self._close_requested
        size = tuple(self.window.buffer_size)
        self.samples = effective_samples(self.ctx, config.samples)
        self.msaa = MsaaTarget(self.ctx, size, self.samples) if self.samples else None
        self.scene: GLScene | None = GLScene(self.ctx, scene.parts, config, size, flip_y=False)
        self.should_close = False
        self.frames = 0
        self.swap_lag = 1 if config.overlap else 0
        self._unshown = False
        """A frame is drawn and waits for its swap (overlap)."""

    def _resized(self, width: int, height: int) -> None:
        if width > 0 and height > 0:
            assert self.scene is not None, "resized after close()"
            self.scene.set_camera(self.scene.camera, (width, height))
            if self.msaa is not None:
                self.msaa.resize((width, height))

    def _close_requested(self) -> None:
        self.should_close = True

    @property
    def size(self) -> tuple[int, int]:
        """The framebuffer size now (it changes when the user resizes the window)."""
        return tuple(self.window.buffer_size)

    def draw(self, mesh: Mesh, time_: float) -> None:
        window = self.window
        window._window.switch_to()  # an offscreen context may have been bound since
        assert self.scene is not None, "draw() after close()"
        if self._unshown:
            self._swap()  # the frame drawn last time, rasterized meanwhile
        if self.msaa is not None:
            assert self.msaa.fbo is not None  # released only in close()
            self.msaa.fbo.use()
            self.scene.draw(mesh)
            self.msaa.resolve(self.ctx.screen)
        else:
            window.use()
            self.scene.draw(mesh)
        self.frames += 1
        if self.swap_lag:
            gl_flush()  # the rasterizer's threads start on it now
            self._unshown = True
        else:
            self._swap()

    def _swap(self) -> None:
        window = self.window
        window.swap_buffers()  # also dispatches events: Esc, close button, resize
        self.last_swap_time = time.monotonic()
        self._unshown = False
        if window.is_closing:
            self.should_close = True

    def read_screen(self) -> np.ndarray:
        """What the back buffer holds now, as uint8 (h, w, 3) rows top first (for tests)."""
        w, h = self.window.buffer_size
        data = self.ctx.screen.read(viewport=(0, 0, w, h), components=3, alignment=1)
        return np.frombuffer(data, dtype=np.uint8).reshape(h, w, 3)[::-1]

    def close(self) -> None:
        window = getattr(self, "window", None)
        if window is None:
            return
        self.window = None
        scene = getattr(self, "scene", None)
        if scene is not None:
            scene.release()
            self.scene = None
        msaa = getattr(self, "msaa", None)
        if msaa is not None:
            msaa.release()
            self.msaa = None
        try:
            if not window.is_closing:
                window.close()
            else:
                window._window.close()  # the close button only flagged it
        except Exception:  # the display went away; nothing left to release
            pass
        window.destroy()
        self.should_close = True


def _create_window(config: WindowRenderer.Config):
    try:
        with warnings.catch_warnings():  # its scene module imports PyGLM the deprecated way
            warnings.simplefilter("ignore", PendingDeprecationWarning)
            import moderngl_window
    except ImportError as exc:
        raise StageError(
            f"renderer window: moderngl-window is not installed ({exc}): pip install 'mimika[live]'"
        ) from None
    try:
        window_cls = moderngl_window.get_local_window_cls(config.backend)
    except Exception as exc:  # pyglet connects to the display on import
        if "Display" in type(exc).__name__ or "connect" in str(exc).lower():
            raise StageError(f"renderer window: cannot open a window ({_no_display(exc)})") from None
        raise StageError(f"renderer.backend: cannot load window backend '{config.backend}': {exc}") from None
    w, h = config.size
    release_current_egl()
    try:
        window = window_cls(  # multisampling happens in an FBO
            samples=0,
            title=config.title,
            gl_version=(3, 3),
            size=(w, h),
            resizable=config.resizable,
            fullscreen=config.fullscreen,
            vsync=config.vsync,
        )
    except Exception as exc:  # no display, no GLX, no OpenGL 3.3
        detail = " ".join(str(exc).split()) or type(exc).__name__
        raise StageError(
            f"renderer window: cannot open a window ({detail}); is DISPLAY a running X server?"
        ) from None
    moderngl_window.activate_context(window=window)
    return window


def _no_display(exc: Exception) -> str:
    display = os.environ.get("DISPLAY")
    where = f"DISPLAY={display}" if display else "DISPLAY is not set"
    return f"no X display: {where}; {' '.join(str(exc).split())}"
