"""FXAA for the offline renderers: the scene drawn into a texture, then one screen pass
that blends stair steps along the edges it finds (supersampling or MSAA costs llvmpipe
about twice the frame; this pass a small fraction of it).

The pass runs only inside the screen box of the mesh's bounding box (the background is
flat and has no edges to blend); the rest of the frame is copied as drawn.
"""

from __future__ import annotations

import moderngl
import numpy as np

from mimika.pipeline.api import Mesh

from . import shaders

_SCREEN_TRIANGLE = np.array([-1, -1, 3, -1, -1, 3], dtype=np.float32)
MARGIN = 3
"""Pixels added round the mesh's screen box: the pass reads up to two pixels outside an edge."""


class FxaaTarget:
    """A colour-texture + depth framebuffer to draw into, and the pass into another one."""

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int]) -> None:
        self.ctx = ctx
        self.size = size
        self.color = ctx.texture(size, 4)
        self.color.filter = (moderngl.LINEAR, moderngl.LINEAR)  # the pass reads between pixels
        self.color.repeat_x = self.color.repeat_y = False
        self.depth = ctx.depth_renderbuffer(size)
        self.fbo: moderngl.Framebuffer | None = ctx.framebuffer(
            color_attachments=[self.color], depth_attachment=self.depth
        )
        self.program = ctx.program(vertex_shader=shaders.SCREEN_VERTEX, fragment_shader=shaders.FXAA_FRAGMENT)
        texel = self.program["u_texel"]
        assert isinstance(texel, moderngl.Uniform)
        texel.value = (1.0 / size[0], 1.0 / size[1])
        self.quad = ctx.buffer(_SCREEN_TRIANGLE.tobytes())
        self.vao = ctx.vertex_array(self.program, [(self.quad, "2f", "in_pos")])

    def apply(
        self,
        destination: moderngl.Framebuffer,
        box: tuple[int, int, int, int] | None,
        background: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ) -> None:
        """The drawn frame into `destination`, anti-aliased inside `box` (x, y, w, h in
        framebuffer pixels; None: everywhere) and `background` outside it (a clear costs
        llvmpipe far less than copying the frame)."""
        assert self.fbo is not None, "apply() after release()"
        ctx = self.ctx
        if box is not None:
            destination.clear(*background, 1.0)
            if box[2] <= 0 or box[3] <= 0:
                return
        destination.use()
        ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        self.color.use(0)
        whole = (0, 0, *self.size)
        destination.scissor = box or whole
        self.vao.render(moderngl.TRIANGLES)
        destination.scissor = whole

    def release(self) -> None:
        if self.fbo is None:
            return
        for obj in (self.vao, self.quad, self.program, self.fbo, self.color, self.depth):
            obj.release()
        self.fbo = None


def screen_box(
    mesh: Mesh, clip: np.ndarray, size: tuple[int, int], drawn: list[np.ndarray] | None = None
) -> tuple[int, int, int, int] | None:
    """Framebuffer pixels (x, y, w, h) covering the bounding box of the mesh's drawn vertices
    (`drawn`: per part, the vertex rows its triangles use; a trimmed surface's cut-away
    vertices can lie anywhere) as `clip` (projection @ view) sees it, grown by MARGIN;
    None when a corner lies behind the camera (no bound)."""
    if drawn is None:
        points = [np.asarray(v)[:, :3] for v in mesh.vertices]
    else:
        points = [np.asarray(v)[r, :3] for v, r in zip(mesh.vertices, drawn, strict=True)]
    lows = [p.min(axis=0) for p in points if len(p)]
    highs = [p.max(axis=0) for p in points if len(p)]
    if not lows:
        return (0, 0, 0, 0)
    low, high = np.min(lows, axis=0), np.max(highs, axis=0)
    corners = np.array(
        [[x, y, z, 1.0] for x in (low[0], high[0]) for y in (low[1], high[1]) for z in (low[2], high[2])]
    )
    q = corners @ (clip @ np.asarray(mesh.model, np.float64)).T
    if np.any(q[:, 3] <= 1e-6):
        return None
    ndc = q[:, :2] / q[:, 3:4]
    w, h = size
    x0 = int(np.floor((ndc[:, 0].min() + 1.0) * 0.5 * w)) - MARGIN
    x1 = int(np.ceil((ndc[:, 0].max() + 1.0) * 0.5 * w)) + MARGIN
    y0 = int(np.floor((ndc[:, 1].min() + 1.0) * 0.5 * h)) - MARGIN
    y1 = int(np.ceil((ndc[:, 1].max() + 1.0) * 0.5 * h)) + MARGIN
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
    return (x0, y0, max(x1 - x0, 0), max(y1 - y0, 0))
