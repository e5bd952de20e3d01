"""Each part's topology for the renderer, built once per animator."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, cast

import numpy as np

from mimika.pipeline.api import PartTopology

from .decimate import Reduction
from .model import HeadModel, Part
from .surface import grid_indices, grid_uv


def part_topologies(
    model: HeadModel,
    sizes: dict[str, tuple[int, int]],
    photo: tuple[np.ndarray, np.ndarray] | None,
    triangles: dict[str, np.ndarray] | None = None,
    reduced: dict[str, Reduction] | None = None,
) -> tuple[tuple[PartTopology, ...], dict[str, np.ndarray]]:
    """What the renderer draws of each part: triangles (those a trimming texture cuts away
    dropped), uv, texture and material; `photo` is the head's (texture, uv) from a photo;
    `triangles` replaces a grid's cells by a part's own (an adaptive triangulation): that
    part then has only the grid vertices its triangles use, whose grid rows `drawn` gives;
    `reduced` replaces a mesh part by its decimation."""
    parts = []
    drawn: dict[str, np.ndarray] = {}
    for part in model.parts:
        nu, nv = sizes[part.name]
        own = (triangles or {}).get(part.name)
        if part.kind == "mesh":
            reduction = (reduced or {}).get(part.name)
            indices = part.arrays["triangles"].astype(np.uint32)
            if reduction is not None:
                indices, nu = reduction.triangles, len(reduction.neutral)
            uv = part.arrays.get("uv")  # a textured mesh (the lash cards) is never decimated
            own_occlusion = part.arrays.get("occlusion")  # the teeth's: their depth behind the lips
            if own_occlusion is not None and reduction is not None:
                own_occlusion = reduction.cluster_means(own_occlusion)
            parts.append(
                PartTopology(
                    name=part.name,
                    indices=indices,
                    uv=np.zeros((nu, 2), np.float32) if uv is None else uv,
                    texture=part.texture,
                    occlusion=None if own_occlusion is None else np.asarray(own_occlusion, np.float32),
                    **_drawing(part),
                )
            )
            continue
        uv = grid_uv(nu, nv)
        texture = part.texture
        if part.kind == "head" and photo is not None:
            texture, uv = photo
        if own is None:
            indices = _untrimmed_triangles(grid_indices(nu, nv), uv, texture)
        else:
            rows, indices = compact(_inside_trim(own, uv, texture, nu))
            drawn[part.name], uv = rows, uv[rows]
        parts.append(
            PartTopology(
                name=part.name,
                indices=indices,
                uv=uv,
                texture=texture,
                **_drawing(part),
            )
        )
    return tuple(parts), drawn


def _drawing(part: Part) -> dict[str, Any]:
    """How renderers draw a part, from its params and material: the same for every kind (a
    mesh part's flags and a surface's were read apart, and one of them missed `cards`)."""
    params = part.params
    return {
        "occludes": bool(params.get("occludes", True)),
        "strands": bool(params.get("strands", False)),
        "cards": bool(params.get("cards", False)),
        "two_sided": bool(params.get("two_sided", False)),
        "shell": "hair" in params,
        "still": bool(params.get("body", False)),
        "color": _rgb(part.color),
        "specular": part.specular,
        "shininess": part.shininess,
    }


def compact(triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(the vertex rows used, the triangles renumbered into them)."""
    rows, inverse = np.unique(triangles, return_inverse=True)
    return rows.astype(np.int64), inverse.reshape(triangles.shape).astype(np.uint32)


def _inside_trim(triangles: np.ndarray, uv: np.ndarray, texture: np.ndarray | None, cells: int) -> np.ndarray:
    """Drop the triangles whose texel box (grown by a grid cell) holds no kept texel of an
    RGBA texture: an adaptive triangle may be many cells wide, so its corners alone do not
    tell whether it covers some of the surface."""
    if texture is None or texture.ndim != 3 or texture.shape[2] != 4:
        return triangles
    kept = texture[..., 3] >= 128
    h, w = kept.shape
    corners = uv[triangles.astype(np.int64)]  # (T, 3, 2)
    cell = 1.0 / max(cells - 1, 1)
    c0 = np.clip(np.floor((corners[..., 0].min(1) - cell) * w).astype(int), 0, w)
    c1 = np.clip(np.ceil((corners[..., 0].max(1) + cell) * w).astype(int), 0, w)
    r0 = np.clip(np.floor((1.0 - corners[..., 1].max(1) - cell) * h).astype(int), 0, h)
    r1 = np.clip(np.ceil((1.0 - corners[..., 1].min(1) + cell) * h).astype(int), 0, h)
    return triangles[kept_in_boxes(kept, r0, r1, c0, c1)]


def kept_in_boxes(
    kept: np.ndarray, rows0: np.ndarray, rows1: np.ndarray, cols0: np.ndarray, cols1: np.ndarray
) -> np.ndarray:
    """Whether each texel box [rows0, rows1) x [cols0, cols1) of a trimming mask holds a kept
    texel, from one summed-area table of the mask."""
    h, w = kept.shape
    table = np.zeros((h + 1, w + 1), np.int64)
    table[1:, 1:] = np.cumsum(np.cumsum(kept, axis=0), axis=1)
    return table[rows1, cols1] - table[rows0, cols1] - table[rows1, cols0] + table[rows0, cols0] > 0


def _untrimmed_triangles(indices: np.ndarray, uv: np.ndarray, texture: np.ndarray | None) -> np.ndarray:
    """Drop the triangles that lie wholly where an RGBA texture trims the surface (alpha 0),
    so the rasterizer never sees them (the fragment shader discards the rest of the cut).
    The kept region is grown by one tessellation cell first, so no kept sliver is lost."""
    if texture is None or texture.ndim != 3 or texture.shape[2] != 4:
        return indices
    kept = texture[..., 3] >= 128  # the shader discards below 1/2
    h, w = kept.shape
    cells = int(np.sqrt(len(uv)))
    grow = int(np.ceil(max(h, w) / max(cells - 1, 1))) + 1
    grown = kept.copy()
    for axis in (0, 1):
        for shift in range(1, grow + 1):
            grown |= np.roll(kept, shift, axis) | np.roll(kept, -shift, axis)
        kept = grown.copy()
    col = np.clip((uv[:, 0] * w).astype(int), 0, w - 1)
    row = np.clip(((1.0 - uv[:, 1]) * h).astype(int), 0, h - 1)
    inside = grown[row, col]
    return indices[inside[indices].any(axis=1)]


def _rgb(color: Sequence[float]) -> tuple[float, float, float]:
    """A part's colour as floats (a model file's is a list of three, read as a tuple)."""
    return cast("tuple[float, float, float]", tuple(float(c) for c in color))  # tuple() has no length
