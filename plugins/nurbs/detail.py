"""Triangles where the detail is: an adaptive triangulation of a fine uniform grid.

A skin surface is still evaluated on a uniform grid (the paper's tessellation), but only a
subset of its vertices is drawn: the right-triangulated irregular network of a
(2^k + 1)^2 grid (the scheme of terrain renderers, Evans, Kirkpatrick and Townsend 2001).
A triangle is split at the midpoint of its long edge while the surface there lies too far
from that edge in any of a set of poses. The error kept at a midpoint is the largest of
the subtree that splits at it, so the two triangles sharing a midpoint always agree and
the mesh has no cracks. Two tolerances decide: the distance between the surface and the
flat triangle (what a silhouette shows) and the angle between the surface's normal and
the interpolated one (what the vertex light shows). Forced vertices (borders, seams,
trimming edges) keep every triangle of the fine grid around them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .fast import Tessellator
from .topology import kept_in_boxes


def grid_side(vertices: int) -> int:
    """The smallest 2^k + 1 that is at least `vertices`: the grids this module splits."""
    side = 3
    while side < vertices:
        side = 2 * side - 1
    return side


@dataclass(frozen=True)
class _Level:
    """The triangles of one depth of the split tree, as flat grid indices (row * side + col)."""

    a: np.ndarray
    b: np.ndarray
    """a-b is the long edge."""
    c: np.ndarray
    """The right angle."""
    m: np.ndarray
    """The midpoint of a-b, where the triangle splits (into c, a, m and b, c, m)."""


def _levels(side: int) -> list[_Level]:
    """Every splittable triangle of the tree, root first (two halves of the square)."""
    t = side - 1
    ax, ay = np.array([0, t]), np.array([0, t])
    bx, by = np.array([t, 0]), np.array([t, 0])
    cx, cy = np.array([t, 0]), np.array([0, t])
    levels = []
    while (ax[0] + bx[0]) % 2 == 0 and (ay[0] + by[0]) % 2 == 0:  # a long edge of one cell's
        mx, my = (ax + bx) // 2, (ay + by) // 2  # diagonal has no grid midpoint
        levels.append(_Level(ay * side + ax, by * side + bx, cy * side + cx, my * side + mx))
        ax, ay, bx, by, cx, cy = (
            np.concatenate([cx, bx]), np.concatenate([cy, by]),
            np.concatenate([ax, cx]), np.concatenate([ay, cy]),
            np.concatenate([mx, mx]), np.concatenate([my, my]),
        )  # fmt: skip
    return levels


@dataclass(frozen=True)
class DetailTree:
    """The split tree of one grid with its errors over a set of poses."""

    side: int
    levels: list[_Level]
    distance: np.ndarray
    """(side * side,) metres: per midpoint, the largest distance its subtree's triangles
    leave between the surface and their long edges (inf where forced)."""
    angle: np.ndarray
    """(side * side,) radians: the same for the normal."""

    def triangles(self, distance: float, angle: float) -> np.ndarray:
        """(T, 3) grid indices, counter-clockwise as grid_indices' are: each triangle split
        while its midpoint's distance or angle is over the tolerance."""
        found = []
        a, b, c = self.levels[0].a, self.levels[0].b, self.levels[0].c
        for _ in self.levels:
            m = _midpoint(a, b, self.side)
            split = (self.distance[m] > distance) | (self.angle[m] > angle)
            found.append(np.stack([a[~split], b[~split], c[~split]], 1))
            a, b, c, m = a[split], b[split], c[split], m[split]
            a, b, c = np.concatenate([c, b]), np.concatenate([a, c]), np.concatenate([m, m])
        found.append(np.stack([a, b, c], 1))  # halves of a cell: the finest there is
        triangles = np.concatenate(found)
        # in grid order, as a uniform grid's are: neighbours share vertices in a rasterizer's
        # vertex cache and its screen tiles (split order scatters them: 15% slower on llvmpipe)
        order = np.argsort(triangles.min(axis=1), kind="stable")
        return _counter_clockwise(triangles[order], self.side)


def _midpoint(a: np.ndarray, b: np.ndarray, side: int) -> np.ndarray:
    return ((a // side + b // side) // 2) * side + (a % side + b % side) // 2


def _counter_clockwise(triangles: np.ndarray, side: int) -> np.ndarray:
    """Order each triangle as grid_indices does: counter-clockwise in (row, column)."""
    rows, cols = triangles // side, triangles % side
    cross = (rows[:, 1] - rows[:, 0]) * (cols[:, 2] - cols[:, 0]) - (cols[:, 1] - cols[:, 0]) * (
        rows[:, 2] - rows[:, 0]
    )
    flipped = cross < 0
    triangles = triangles.copy()
    triangles[flipped, 1], triangles[flipped, 2] = triangles[flipped, 2], triangles[flipped, 1].copy()
    return triangles.astype(np.uint32)


def detail_tree(poses: np.ndarray, forced: np.ndarray) -> DetailTree:
    """The tree of a (side * side) grid from its vertices in several poses, (P, side * side, 6)
    positions and unit normals; `forced` (side * side,) bool: vertices whose triangles are
    never merged."""
    side = round(np.sqrt(poses.shape[1]))
    levels = _levels(side)
    distance = np.zeros(side * side)
    angle = np.zeros(side * side)
    # float32 and one square root or arccos per vertex after the max over poses: the set-up
    # gathers (poses x vertices) arrays at every level, and memory traffic is its cost
    # (vertex, pose, xyz) so that a vertex's poses are gathered as one contiguous row
    points = np.ascontiguousarray(poses[..., :3].transpose(1, 0, 2), dtype=np.float32)
    normals = np.ascontiguousarray(poses[..., 3:6].transpose(1, 0, 2), dtype=np.float32)
    for depth in range(len(levels) - 1, -1, -1):
        level = levels[depth]
        a, b, c, m = level.a, level.b, level.c, level.m
        gap = points[m] - 0.5 * (points[a] + points[b])
        own_distance = np.sqrt(np.einsum("ipj,ipj->ip", gap, gap).max(axis=1)).astype(np.float64)
        mean = normals[a] + normals[b]
        length = np.sqrt(np.einsum("ipj,ipj->ip", mean, mean))
        cosine = np.einsum("ipj,ipj->ip", mean, normals[m]) / np.maximum(length, 1e-12)
        own_angle = np.arccos(np.clip(cosine.min(axis=1), -1.0, 1.0)).astype(np.float64)
        if depth == len(levels) - 1:
            hard = forced[a] | forced[b] | forced[c] | forced[m]
            own_distance = np.where(hard, np.inf, own_distance)
        else:
            left, right = _midpoint(c, a, side), _midpoint(b, c, side)
            own_distance = np.maximum(own_distance, np.maximum(distance[left], distance[right]))
            own_angle = np.maximum(own_angle, np.maximum(angle[left], angle[right]))
        np.maximum.at(distance, m, own_distance)
        np.maximum.at(angle, m, own_angle)
    return DetailTree(side, levels, distance, angle)


def fixed_vertices(tess: Tessellator, texture: np.ndarray | None, welded: np.ndarray | None) -> np.ndarray:
    """(nu * nv,) bool: the vertices of a tessellator's grid whose triangles stay as fine as
    the grid: its border where the trimming keeps it (seams with other surfaces, a closed
    direction's join), its poles, and the vertices a weld moves."""
    nu, nv = tess.nu, tess.nv
    border = np.zeros((nu, nv), bool)
    border[[0, -1], :] = border[:, [0, -1]] = True
    fixed = border.ravel()
    if texture is not None and texture.ndim == 3 and texture.shape[2] == 4:
        fixed &= _kept(texture[..., 3] >= 128, nu, nv)  # a border the trimming hides is free
    if tess._fix_dst is not None:
        fixed[tess._fix_dst] = fixed[tess._fix_src] = True
    if welded is not None:
        fixed[np.asarray(welded, np.int64)] = True
    return fixed


def _kept(kept: np.ndarray, nu: int, nv: int) -> np.ndarray:
    """Grid vertices with a kept texel within a cell of them (u runs along the texture's
    columns, v up its rows, as in grid_uv)."""
    h, w = kept.shape
    u = np.linspace(0.0, 1.0, nu)
    v = np.linspace(0.0, 1.0, nv)
    c0 = np.clip(np.floor((u - 1.0 / (nu - 1)) * w).astype(int) - 1, 0, w)
    c1 = np.clip(np.ceil((u + 1.0 / (nu - 1)) * w).astype(int) + 1, 0, w)
    r0 = np.clip(np.floor((1.0 - v - 1.0 / (nv - 1)) * h).astype(int) - 1, 0, h)
    r1 = np.clip(np.ceil((1.0 - v + 1.0 / (nv - 1)) * h).astype(int) + 1, 0, h)
    cols0, rows0 = np.meshgrid(c0, r0, indexing="ij")
    cols1, rows1 = np.meshgrid(c1, r1, indexing="ij")
    return kept_in_boxes(kept, rows0, rows1, cols0, cols1).ravel()


def tree_from_errors(distance: np.ndarray, angle: np.ndarray) -> DetailTree:
    """A tree whose errors were computed before (the animator's set-up cache)."""
    side = round(np.sqrt(len(distance)))
    return DetailTree(side, _levels(side), np.asarray(distance, np.float64), np.asarray(angle, np.float64))
