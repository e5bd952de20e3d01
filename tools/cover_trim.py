"""The scalp trimmed where it stands out through the face (tools/ict_model.py builds it).

The face and the scalp are fitted apart, 84 x 84 and 36 x 36 control points, to ICT's face
and back-of-head regions, which meet along one edge loop. Near it each surface is off by its
fit error, the coarse scalp's by millimetres, so along the face's border the two overlap and
cross each other: a thin wedge of scalp stood out through the cheek below each ear, a dark
line from the earlobe down in every three-quarter view. A scalp texel in front of the
kept face (or crossing it), away from the face's own edge, is trimmed: the face shows there,
and the scalp runs on hidden under it, so no gap opens at the face's edge. Two places look
the same and are not: the back of an ear faces the head behind it, so the head stands in
front of it, and a fold of scalp lies behind the upper ear; both show from behind, where the
ear does not cover them. So the face covers only where it looks out from the skull, and only
what is in front of it. (The scalp's own normals cannot tell: where it stood through the
cheek it folds, turned up to 140 degrees from the face.)
"""

from __future__ import annotations

import numpy as np

REACH_M = 4e-3
"""A scalp texel this near the kept face is covered by it (the scalp is off by up to 3 mm)."""
MARGIN = 6
"""Texels of the face's grid (about 0.55 mm at 512): a face point this near its own edge
covers nothing, so the scalp is kept under the face's border and the two meet without a gap.
At 3 the wedge went, and with it the scalp that bridges the face's edge behind the earlobe:
seen from behind, a sliver of background opened there."""
OUTWARD = 0.3
"""A face point covers only where its normal leans this far away from the skull's centre
(the cheek over the wedge 0.55-0.79; the backs of the ears -0.32 to -0.19)."""
BEHIND_M = 5e-4
"""A scalp texel less than this behind the face counts as standing out (the two cross)."""


def eroded(mask: np.ndarray, steps: int) -> np.ndarray:
    """`mask` less every texel within `steps` (8-connected) of a texel outside it or of its
    border."""
    inner = mask.copy()
    for _ in range(steps):
        padded = np.pad(inner, 1, constant_values=False)
        rows, cols = inner.shape
        inner = np.logical_and.reduce(
            [padded[1 + dr : 1 + dr + rows, 1 + dc : 1 + dc + cols] for dr in (-1, 0, 1) for dc in (-1, 0, 1)]
        )
    return inner


def nearest(points: np.ndarray, queries: np.ndarray, reach: float) -> np.ndarray:
    """For each query, the index of the nearest of `points` within `reach`, or -1.

    Both (N, 3). Points are binned in cells `reach` wide, so a query's neighbours within
    reach lie in the 27 cells round its own."""
    found = np.full(len(queries), -1)
    if not len(points) or not len(queries):
        return found
    cells = np.floor(points / reach).astype(np.int64)
    order = np.lexsort(cells.T[::-1])
    keys, starts = np.unique(cells[order], axis=0, return_index=True)
    bounds = dict(zip(map(tuple, keys), zip(starts, [*starts[1:], len(order)], strict=True), strict=True))
    query_cells = np.floor(queries / reach).astype(np.int64)
    by_cell = np.lexsort(query_cells.T[::-1])
    groups, group_starts = np.unique(query_cells[by_cell], axis=0, return_index=True)
    offsets = np.stack(np.meshgrid(*[(-1, 0, 1)] * 3, indexing="ij"), -1).reshape(-1, 3)
    for cell, members in zip(groups, np.split(by_cell, group_starts[1:]), strict=True):
        spans = [bounds.get(tuple(cell + offset)) for offset in offsets]
        candidates = np.concatenate(
            [order[a:b] for a, b in (s for s in spans if s is not None)] or [order[:0]]
        )
        if not len(candidates):
            continue
        distance = np.linalg.norm(queries[members, None, :] - points[None, candidates, :], axis=-1)
        best = np.argmin(distance, axis=1)
        near = distance[np.arange(len(members)), best] <= reach
        found[members[near]] = candidates[best[near]]
    return found


def covered(
    kept: np.ndarray,
    points: np.ndarray,
    cover_kept: np.ndarray,
    cover_points: np.ndarray,
    cover_normals: np.ndarray,
    centre: np.ndarray,
    reach: float = REACH_M,
    margin: int = MARGIN,
) -> np.ndarray:
    """The texels of `kept` (a chart's mask; `points`, its surface at each texel, (rows,
    columns, 3)) that stand out through the cover's kept surface: their nearest kept cover
    point within `reach` is at least `margin` texels inside the cover's mask and faces away
    from `centre` (the skull's), and they lie in front of it or less than BEHIND_M behind."""
    rows, cols = np.nonzero(kept)
    inner = eroded(cover_kept, margin)[cover_kept]
    found = nearest(cover_points[cover_kept], points[rows, cols], reach)
    hit = found >= 0
    at, normal = cover_points[cover_kept][found[hit]], cover_normals[cover_kept][found[hit]]
    out = at - centre
    outward = np.einsum("kc,kc->k", normal, out) / np.linalg.norm(out, axis=1)
    ahead = np.einsum("kc,kc->k", points[rows[hit], cols[hit]] - at, normal)
    hit[hit] = inner[found[hit]] & (outward >= OUTWARD) & (ahead > -BEHIND_M)
    result = np.zeros_like(kept)
    result[rows[hit], cols[hit]] = True
    return result
