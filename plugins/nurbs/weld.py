"""Welding two skin surfaces where their trimmed edges meet (the face and the back of the head).

The fitted skin is one surface per UV chart, fitted apart; along the seam each ends
where its chart ends (its trimming mask grown a little, so the two overlap) and
neither has the other's tangent plane, so a render shows the seam as a thin light or
dark line, and as a slit where the overlap is thin. A `Weld` blends the tessellated
vertices of one surface near its seam edge toward the nearest points of the other
(position and normal): weight 1/2 on the edge, fading to 0 a band inside it and
rising to 1 outside it. Welding both ways makes the two meet halfway along the edge,
with one normal, so the seam shades as one surface. The blend is found once, on the
neutral nets (after an identity), and each frame adds it as a fixed offset: the seam
runs down the side of the head and neck, where expressions move both surfaces alike,
and evaluating the other surface per frame cost 1-2 ms.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from PIL import Image, ImageFilter

from .fitting import Grid, evaluate, project

BAND_M = 0.004
"""Width of the blend inside an edge, in metres (converted to texels per surface)."""
REACH_M = 0.004
"""Farthest the other surface may be from a vertex for it to weld (else it is no seam: eyes, mouth)."""


@dataclass
class Weld:
    """Blend of one surface's tessellated vertices toward another surface, as fixed offsets."""

    vertex: np.ndarray
    """(K,) rows of the welded surface's vertex array."""
    offset: np.ndarray
    """(K, 6) float32: what each row moves by (position, then normal before renormalising)."""

    def apply(self, vertices: np.ndarray) -> None:
        """Move `vertices` (N, 6) float32 in place by the weld's offsets."""
        if not len(self.vertex):
            return
        rows = vertices[self.vertex] + self.offset
        normal = rows[:, 3:]
        rows[:, 3:] = normal / np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
        vertices[self.vertex] = rows


def edge_weight(alpha: np.ndarray, band: int, uv: np.ndarray) -> np.ndarray:
    """(N,) weight at each uv (rows of (u, v)) from a trimming mask (row 0 at v = 1): 1/2 on
    the mask's edge, 0 at `band` texels inside it or deeper, 1 at `band` texels outside."""
    kept = Image.fromarray((alpha >= 128).astype(np.uint8) * 255)
    depth = np.zeros(alpha.shape, np.float32)
    inside, outside = kept, kept
    for _ in range(band):  # depth counts erosions inside, dilations outside
        inside = inside.filter(ImageFilter.MinFilter(3))
        outside = outside.filter(ImageFilter.MaxFilter(3))
        depth += (np.asarray(inside) > 127).astype(np.float32) - (np.asarray(outside) < 128)
    h, w = alpha.shape
    col = np.clip((uv[:, 0] * w).astype(int), 0, w - 1)
    row = np.clip(((1.0 - uv[:, 1]) * h).astype(int), 0, h - 1)
    return np.clip(0.5 - 0.5 * depth[row, col] / band, 0.0, 1.0)


def make_weld(
    vertices: np.ndarray,
    uv: np.ndarray,
    alpha: np.ndarray,
    texel_m: float,
    other: Grid,
    other_net: np.ndarray,
    other_alpha: np.ndarray,
) -> Weld:
    """The weld of a surface (its neutral tessellated `vertices` (N, 6), their `uv`, its mask
    `alpha` whose texels are about `texel_m` metres) toward another surface (grid, net, mask)."""
    band = max(2, round(BAND_M / texel_m))
    weight = edge_weight(alpha, band, uv)
    near = np.flatnonzero(weight > 0.0)
    pts = vertices[near, :3].astype(np.float64)
    # start each projection from the nearest of a coarse sampling of the other surface
    grid_u, grid_v = np.meshgrid(np.linspace(0, 1, 120), np.linspace(0, 1, 120), indexing="ij")
    gu, gv = grid_u.ravel(), grid_v.ravel()
    samples = evaluate(other, other_net, gu, gv)[0]
    best = np.empty(len(pts), int)
    for start in range(0, len(pts), 1024):
        p = pts[start : start + 1024]
        best[start : start + 1024] = np.argmin(np.sum(samples**2, 1)[None, :] - 2.0 * p @ samples.T, axis=1)
    u, v, dist = project(other, other_net, pts, gu[best], gv[best], steps=8)
    h, w = other_alpha.shape
    shown = other_alpha[np.clip(((1 - v) * h).astype(int), 0, h - 1), np.clip((u * w).astype(int), 0, w - 1)]
    ok = (dist < REACH_M) & (shown >= 128)
    near, u, v = near[ok], u[ok], v[ok]
    point, su, sv = evaluate(other, other_net, u, v)
    normal = np.cross(su, sv)
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-30)
    own = vertices[near].astype(np.float64)
    if np.sum(np.einsum("kc,kc->k", normal, own[:, 3:])) < 0:
        normal = -normal
    offset = weight[near, None] * (np.hstack([point, normal]) - own)
    return Weld(near, offset.astype(np.float32))
