"""Multisampled drawing targets, shared by the offscreen renderers and the window.

The window's own framebuffer is always single-sampled; multisampling happens in an
FBO resolved into it, so the sample count can be chosen after the context is known.
"""

from __future__ import annotations

import moderngl

SOFTWARE_RENDERERS = ("llvmpipe", "softpipe", "swrast", "software rasterizer")
DEFAULT_SAMPLES_GPU = 4


def is_software(ctx: moderngl.Context) -> bool:
    renderer = str(ctx.info.get("GL_RENDERER", "")).lower()
    return any(name in renderer for name in SOFTWARE_RENDERERS)


def effective_samples(ctx: moderngl.Context, wanted: int | None) -> int:
    """`wanted` capped by the driver; None: 4 on a GPU, off on a software rasterizer
    (4x costs llvmpipe about twice the frame)."""
    if wanted is None:
        wanted = 0 if is_software(ctx) else DEFAULT_SAMPLES_GPU
    wanted = min(wanted, int(ctx.max_samples))
    return wanted if wanted > 1 else 0


class MsaaTarget:
    """A multisampled colour + depth framebuffer, resolved into another one after drawing."""

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int], samples: int) -> None:
        self.ctx = ctx
        self.samples = samples
        self.fbo: moderngl.Framebuffer | None = None
        self.resize(size)

    def resize(self, size: tuple[int, int]) -> None:
        self.release()
        self.size = size
        self.fbo = self.ctx.framebuffer(
            color_attachments=[self.ctx.renderbuffer(size, 4, samples=self.samples)],
            depth_attachment=self.ctx.depth_renderbuffer(size, samples=self.samples),
        )

    def resolve(self, destination: moderngl.Framebuffer) -> None:
        assert self.fbo is not None, "resolve() after release()"
        self.ctx.copy_framebuffer(destination, self.fbo)

    def release(self) -> None:
        if self.fbo is not None:
            for attachment in (*self.fbo.color_attachments, self.fbo.depth_attachment):
                attachment.release()
            self.fbo.release()
            self.fbo = None
