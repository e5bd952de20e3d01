"""Welding two skin surfaces where their trimmed edges meet (the face and the back of the head).

The fitted skin is one surface per UV chart, fitted apart; along the seam each ends
where its chart ends (its trimming mask grown a little, so the two overlap) and
neither has the other's tangent plane, so a render shows the seam as a thin light or
dark line, and as a slit where the overlap is thin. A `Weld` blends the tessellated
vertices of one surface near its seam edge toward the nearest points of the other
(position and normal): weight 1/2 on the edge, fading to 0 a band inside it and
rising to 1 outside it. Welding both ways makes the two meet halfway along the edge,
with one normal, so the seam shades as one surface. Which vertices weld, how much,
and where on the other surface (its parameters, hence its basis values) are found
once, on the neutral nets (after an identity); each frame the other surface's point
and normal there are recomputed from its posed net (a gather of 16 control points per
vertex), so when a target moves the two sides of the seam differently (jawOpen moves
the neck) they still meet and no crack opens.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .fitting import Grid, evaluate, project

BAND_M = 0.004
"""Width of the blend inside an edge, in metres (converted to texels per surface)."""
REACH_M = 0.004
"""Farthest the other surface may be from a vertex for it to weld (else it is no seam: eyes, mouth)."""


@dataclass
class Weld:
    """Blend of one surface's tessellated vertices toward another surface's points at fixed
    parameters, recomputed from the other's posed net each frame."""

    vertex: np.ndarray
    """(K,) rows of the welded surface's vertex array."""
    weight: np.ndarray
    """(K, 1) float32: how far each row moves toward the other surface (1/2 on the edge)."""
    index: np.ndarray
    """(K, 16) flat control indices of the other surface at each row's nearest point."""
    basis: np.ndarray
    """(3, K, 16) float32: basis values, d/du and d/dv there (fixed: the knots do not move;
    plugins/web exports this layout)."""
    sign: float = 1.0
    """+1 or -1: the other surface's S_u x S_v turned to this one's outward normal."""

    def __post_init__(self) -> None:
        self._rows = np.ascontiguousarray(self.basis.transpose(1, 0, 2), dtype=np.float64)
        """(K, 3, 16): the basis per vertex, for batched matmuls (einsum was 4x slower)."""

    def frame(self, other_net: np.ndarray) -> np.ndarray:
        """(K, 3, 3): the other surface's point, S_u and S_v at each row's parameters, for its net
        (n, m, 3) or a displacement of it: linear in the net, so a pose's frame is the neutral
        frame plus the weighted frames of the targets' displacements (see apply_frame)."""
        return np.matmul(self._rows, other_net.reshape(-1, 3)[self.index])

    def apply(self, vertices: np.ndarray, other_net: np.ndarray) -> None:
        """Move `vertices` (N, 6) float32 in place toward the other surface posed as `other_net`
        (n, m, 3): a target moves both sides of the seam, so the weld follows it and no crack opens."""
        self.apply_frame(vertices, self.frame(other_net))

    def apply_frame(self, vertices: np.ndarray, frame: np.ndarray) -> None:
        """As apply, from the other surface's frame (K, 3, 3) at the rows (see frame)."""
        if not len(self.vertex):
            return
        point, su, sv = frame[:, 0], frame[:, 1], frame[:, 2]
        # S_u x S_v by rolled components (np.cross on these strided rows cost 0.5 ms)
        normal = su[:, [1, 2, 0]] * sv[:, [2, 0, 1]] - su[:, [2, 0, 1]] * sv[:, [1, 2, 0]]
        normal *= self.sign
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
        rows = vertices[self.vertex]
        rows[:, :3] += self.weight * (point - rows[:, :3])
        blended = rows[:, 3:] + self.weight * (normal - rows[:, 3:])
        rows[:, 3:] = blended / np.maximum(np.linalg.norm(blended, axis=1, keepdims=True), 1e-12)
        vertices[self.vertex] = rows


def edge_weight(alpha: np.ndarray, band: int, uv: np.ndarray) -> np.ndarray:
    """(N,) weight at each uv (rows of (u, v)) from a trimming mask (row 0 at v = 1): 1/2 on
    the mask's edge, 0 at `band` texels inside it or deeper, 1 at `band` texels outside.

    Depth counts, for k = 1..band, the square windows of side 2k + 1 round the texel that
    lie wholly inside the mask (k erosions by 3 x 3), less those wholly outside it (k
    dilations). Each window is summed from an integral image at the uv points only: the
    whole-mask filters this replaces cost a second per animator on a 1024-texel mask."""
    kept = (alpha >= 128).astype(np.int64)
    h, w = kept.shape
    table = np.zeros((h + 1, w + 1), np.int64)
    table[1:, 1:] = kept.cumsum(0).cumsum(1)
    col = np.clip((uv[:, 0] * w).astype(int), 0, w - 1)
    row = np.clip(((1.0 - uv[:, 1]) * h).astype(int), 0, h - 1)
    depth = np.zeros(len(uv), np.float64)
    for k in range(1, band + 1):  # windows clipped at the border, as edge-replicating filters see them
        r0, r1 = np.maximum(row - k, 0), np.minimum(row + k + 1, h)
        c0, c1 = np.maximum(col - k, 0), np.minimum(col + k + 1, w)
        inside = table[r1, c1] - table[r0, c1] - table[r1, c0] + table[r0, c0]
        area = (r1 - r0) * (c1 - c0)
        depth += (inside == area).astype(np.float64) - (inside == 0)
    return np.clip(0.5 - 0.5 * depth / band, 0.0, 1.0)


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
    index, value, du, dv = other.basis(u, v)
    _, su, sv = evaluate(other, other_net, u, v)
    normal = np.cross(su, sv)
    own = vertices[near, 3:].astype(np.float64)
    sign = -1.0 if np.sum(np.einsum("kc,kc->k", normal, own)) < 0 else 1.0
    basis = np.stack([value, du, dv]).astype(np.float32)
    return Weld(near, weight[near, None].astype(np.float32), index, basis, sign)
