"""Dynamic time warping between two feature sequences, in memory that grows with their length.

A sequence pair small enough (`FULL_CELLS`) is warped over the whole matrix. A longer one
is first warped at a quarter of the frame rate (recursively, as FastDTW does), and the
full-rate warp searches only a band around that coarse path, `RADIUS` frames either side.
Each row of the band is computed with vector operations: with the steps (1,0), (0,1) and
(1,1), a cell is its row's running minimum of (the best of the row above) - (cumulative
cost), plus the cumulative cost, so only the rows, never the cells, are a Python loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FULL_CELLS = 100_000
FACTOR = 4
RADIUS = 10


@dataclass(frozen=True)
class Warp:
    path: np.ndarray
    """(K, 2) matched frame pairs (reference, recording), from (0, 0) to (N-1, M-1)."""
    mean_cost: float
    """Mean distance of the matched pairs."""


def warp(ref: np.ndarray, rec: np.ndarray) -> Warp:
    """The cheapest monotone match of every frame of `ref` with frames of `rec`."""
    path = _path(ref.astype(np.float32), rec.astype(np.float32))
    cost = np.linalg.norm(ref[path[:, 0]] - rec[path[:, 1]], axis=1)
    return Warp(path, float(cost.mean()))


def _path(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    n, m = len(x), len(y)
    if n * m <= FULL_CELLS or min(n, m) < 4 * FACTOR:
        lo = np.zeros(n, np.int64)
        hi = np.full(n, m, np.int64)
        return _banded(x, y, lo, hi)
    coarse = _path(pool(x), pool(y))
    lo, hi = _band(coarse, n, m)
    return _banded(x, y, lo, hi)


def pool(x: np.ndarray) -> np.ndarray:
    """Means of FACTOR frames: the sequence at a quarter of its frame rate."""
    n = len(x) // FACTOR * FACTOR
    head = x[:n].reshape(-1, FACTOR, x.shape[1]).mean(axis=1)
    return np.vstack([head, x[n:].mean(axis=0, keepdims=True)]) if n < len(x) else head


def _band(coarse: np.ndarray, n: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Per fine row, the columns [lo, hi) the coarse path covers, widened by RADIUS."""
    lo = np.full(n, m, np.int64)
    hi = np.zeros(n, np.int64)
    for k in range(FACTOR):
        rows = np.minimum(coarse[:, 0] * FACTOR + k, n - 1)
        np.minimum.at(lo, rows, coarse[:, 1] * FACTOR)
        np.maximum.at(hi, rows, np.minimum(m, (coarse[:, 1] + 1) * FACTOR))
    lo = np.maximum(lo - RADIUS, 0)
    hi = np.minimum(hi + RADIUS, m)
    lo = np.minimum.accumulate(lo[::-1])[::-1]
    hi = np.maximum.accumulate(hi)
    lo[0], hi[-1] = 0, m
    return lo, hi


def _band_costs(x: np.ndarray, y: np.ndarray, lo: np.ndarray, width: int, rows: slice) -> np.ndarray:
    """Euclidean distances of rows' frames of `x` to the `width` frames of `y` from `lo` on
    (columns past the end repeat the last frame; the caller ignores them)."""
    idx = np.minimum(lo[rows, None] + np.arange(width), len(y) - 1)
    xs = x[rows]
    d2 = np.einsum("nkd,nkd->nk", y[idx], y[idx]) + np.einsum("nd,nd->n", xs, xs)[:, None]
    d2 -= 2.0 * np.einsum("nkd,nd->nk", y[idx], xs)
    return np.sqrt(np.maximum(d2, 0.0))


BLOCK_ROWS = 2048


def _banded(x: np.ndarray, y: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The cheapest path through the band, each cell remembering the step that reached it
    (0 diagonal, 1 from above, 2 from the left), so the way back is a walk, not a search."""
    n = len(x)
    width = int((hi - lo).max())
    total = np.full((n, width), np.inf)
    step = np.zeros((n, width), np.int8)
    above = np.empty(width + 1)
    costs = _band_costs(x, y, lo, width, slice(0, min(n, BLOCK_ROWS)))
    for i in range(n):
        if i % BLOCK_ROWS == 0 and i:
            costs = _band_costs(x, y, lo, width, slice(i, min(n, i + BLOCK_ROWS)))
        a, b = int(lo[i]), int(hi[i])
        cost = costs[i % BLOCK_ROWS, : b - a]
        if i == 0:
            best = np.full(b - a, np.inf)
            best[0] = cost[0]
            came = np.zeros(b - a, np.int8)
        else:
            pa, pb = int(lo[i - 1]), int(hi[i - 1])
            above[: b - a + 1] = np.inf  # the row above at columns a-1 .. b-1
            s, e = max(pa, a - 1), min(pb, b)
            if e > s:
                above[s - (a - 1) : e - (a - 1)] = total[i - 1, s - pa : e - pa]
            diag, up = above[: b - a], above[1 : b - a + 1]
            came = (up < diag).astype(np.int8)
            best = cost + np.minimum(diag, up)
        cumulative = np.cumsum(cost)
        row = cumulative + np.minimum.accumulate(best - cumulative)
        came[row < best] = 2
        total[i, : b - a] = row
        step[i, : b - a] = came
    return _walk_back(step, lo, hi)


def _walk_back(step: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    i, j = len(step) - 1, int(hi[-1]) - 1
    path = [(i, j)]
    while i > 0 or j > 0:
        move = step[i, j - lo[i]] if i > 0 else 2
        if move == 0:
            i, j = i - 1, j - 1
        elif move == 1:
            i -= 1
        else:
            j -= 1
        path.append((i, j))
    return np.array(path[::-1], np.int64)


def edge_map(path: np.ndarray, n: int) -> np.ndarray:
    """For each reference frame edge k = 0..n (the instant between frames k-1 and k), the
    recording's frame edge it falls on: halfway between the last recording frame matched with
    frame k-1 and the first matched with frame k."""
    first = np.full(n, np.iinfo(np.int64).max)
    last = np.full(n, -1)
    np.minimum.at(first, path[:, 0], path[:, 1])
    np.maximum.at(last, path[:, 0], path[:, 1])
    edges = np.empty(n + 1)
    edges[0] = 0.0
    edges[n] = last[-1] + 1.0
    edges[1:n] = (last[:-1] + 1 + first[1:]) / 2.0
    return np.maximum.accumulate(edges)
