"""The still layer: the background and the parts that stand still in the world
(PartTopology.still: the bust under a swaying head), drawn once per view into a framebuffer
of their own. Each frame then starts as a copy of it, colour and depth, instead of a clear,
and draws only what moves: the bust alone is a quarter of a portrait's shaded pixels on a
software rasterizer, and a background image all of them."""

from __future__ import annotations

import moderngl


class StillLayer:
    """A colour + depth framebuffer shaped like the one it is copied into."""

    def __init__(self, ctx: moderngl.Context, like: moderngl.Framebuffer, view: int) -> None:
        self.ctx = ctx
        self.view = view
        """The scene's view counter when drawn: a new camera, lights or background redraw it."""
        size, samples = like.size, like.samples
        self.fbo = ctx.framebuffer(
            color_attachments=[ctx.renderbuffer(size, 4, samples=samples)],
            depth_attachment=ctx.depth_renderbuffer(size, samples=samples),
        )

    def fits(self, target: moderngl.Framebuffer, view: int) -> bool:
        """Whether it can stand for a clear of `target` in view `view`."""
        return view == self.view and target.size == self.fbo.size and target.samples == self.fbo.samples

    def copy_into(self, target: moderngl.Framebuffer) -> None:
        """`target` as the layer left it; `target` is bound afterwards."""
        self.ctx.copy_framebuffer(target, self.fbo)
        target.use()

    def release(self) -> None:
        for attachment in (*self.fbo.color_attachments, self.fbo.depth_attachment):
            attachment.release()
        self.fbo.release()


def can_hold(ctx: moderngl.Context, target: moderngl.Framebuffer) -> bool:
    """Whether a layer can be copied into `target`: one of ours, RGBA8 with a depth buffer
    (a window's default framebuffer has formats of its own)."""
    if target is ctx.screen or target.depth_attachment is None or len(target.color_attachments) != 1:
        return False
    colour = target.color_attachments[0]
    return colour.components == 4 and colour.dtype == "f1"
