"""Offscreen drawing: a headless context, an MSAA framebuffer resolved into a plain one,
and reads of the result into preallocated memory. Used by snapshot, frames and video."""

from __future__ import annotations

import ctypes
from typing import TYPE_CHECKING

import moderngl
import numpy as np

from mimika.pipeline.api import ConfigError, Mesh, PartTopology, StageError

from .camera import CameraConfig, ViewConfig
from .context import create_headless_context, max_size
from .fxaa import FxaaTarget, screen_box
from .scene import GLScene
from .targets import MsaaTarget, effective_samples, is_software

if TYPE_CHECKING:
    from typing_extensions import Buffer  # collections.abc.Buffer from Python 3.12


def _load_gl_flush():
    """glFlush, which moderngl does not expose: it starts rasterizing what is queued."""
    for name in ("libOpenGL.so.0", "libGL.so.1"):
        try:
            return ctypes.CDLL(name).glFlush
        except (OSError, AttributeError):
            continue
    return lambda: None


gl_flush = _load_gl_flush()


class Offscreen:
    """Renders meshes to RGB images of `config.size`, rows top first."""

    def __init__(
        self,
        parts: tuple[PartTopology, ...],
        config: ViewConfig,
        ctx: moderngl.Context | None = None,
        moving: bool = False,
    ):
        """`moving`: frames of a video (antialias None leaves FXAA off for them on a software
        rasterizer)."""
        ctx_ = ctx or create_headless_context()
        self.ctx: moderngl.Context | None = ctx_  # None once released
        self._own_ctx = ctx is None
        w, h = config.size
        self.size: tuple[int, int] = (w, h)
        limit = max_size(ctx_)
        if w > limit or h > limit:
            self.release()
            raise ConfigError(f"renderer.size: {w}x{h} is larger than this OpenGL allows ({limit} a side)")
        self.samples = effective_samples(ctx_, config.samples)
        self.target: moderngl.Framebuffer | None = ctx_.framebuffer(
            color_attachments=[ctx_.renderbuffer(self.size, 4)],
            depth_attachment=ctx_.depth_renderbuffer(self.size),
        )
        self.msaa = MsaaTarget(ctx_, self.size, self.samples) if self.samples else None
        antialias = config.antialias or ("none" if moving and is_software(ctx_) else "fxaa")
        self.fxaa = FxaaTarget(ctx_, self.size) if antialias == "fxaa" and not self.samples else None
        self.scene = GLScene(ctx_, parts, config, self.size, flip_y=True)

    def render(self, mesh: Mesh) -> None:
        """Draw `mesh`; the result waits in the target until read. Returns once the triangles
        are queued: rasterizing goes on beside the caller until a read needs it."""
        target = self._target()
        with self._context():  # several contexts may live in one thread: bind this one
            if self.msaa is not None:
                assert self.msaa.fbo is not None  # released only with this Offscreen
                self.msaa.fbo.use()
            elif self.fxaa is not None:
                assert self.fxaa.fbo is not None  # released only with this Offscreen
                self.fxaa.fbo.use()
            else:
                target.use()
            self.scene.draw(mesh)
            if self.msaa is not None:
                self.msaa.resolve(target)
            elif self.fxaa is not None:
                scene = self.scene
                box = (
                    None
                    if scene.has_background_image
                    else screen_box(mesh, scene.clip, self.size, scene.drawn)
                )
                self.fxaa.apply(target, box, scene.config.background)
            gl_flush()

    def _context(self) -> moderngl.Context:
        assert self.ctx is not None, "used after release()"
        return self.ctx

    def _target(self) -> moderngl.Framebuffer:
        assert self.target is not None, "used after release()"
        return self.target

    def set_camera(self, camera: CameraConfig) -> None:
        with self._context():
            self.scene.set_camera(camera)

    def finish(self) -> None:
        """Wait until the rasterizer is done with the last render: a one-pixel read waits
        for llvmpipe's threads (glFinish does not). For timing a draw alone."""
        with self._context():
            self._target().read(viewport=(0, 0, 1, 1))

    def read_into(self, out: np.ndarray | memoryview | Buffer, components: int = 3) -> None:
        """Copy the last render into `out` (h*w*components bytes, rows top first): an array,
        a memoryview, a PyAV plane, anything writable with the buffer protocol. Waits for
        the rasterizer to finish it."""
        try:
            with self._context():
                self._target().read_into(out, components=components, alignment=1)
        except Exception as exc:  # moderngl reports a short buffer as a plain Error
            raise StageError(f"reading the rendered frame failed: {exc}") from None

    def image(self, mesh: Mesh) -> np.ndarray:
        """Render and return a new uint8 (h, w, 3) array."""
        self.render(mesh)
        w, h = self.size
        out = np.empty((h, w, 3), dtype=np.uint8)
        self.read_into(out)
        return out

    def release(self) -> None:
        if self.ctx is not None:
            with self.ctx:
                for name in ("scene", "msaa", "fxaa"):
                    obj = getattr(self, name, None)
                    if obj is not None:
                        obj.release()
                        setattr(self, name, None)
                target = getattr(self, "target", None)
                if target is not None:
                    for attachment in (*target.color_attachments, target.depth_attachment):
                        attachment.release()
                    target.release()
                    self.target = None
        if self._own_ctx and self.ctx is not None:
            self.ctx.release()
            self.ctx = None
