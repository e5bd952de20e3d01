"""Fitting one NURBS surface over one UV chart of a polygon mesh, and measuring it honestly.

A chart (the polygons of a mesh that share one UV island) becomes one clamped bicubic
surface whose parameters are the chart's texture coordinates, rescaled to [0, 1]:
the UV map does not fold, so neither does the fitted surface. Steps (fit_chart):
least squares at the UV parameters, then rounds of parameter correction (each
vertex re-projected onto its nearest surface point, then refitted) and knots moved
to where the residual is. Where the chart has no polygons (the eyes, the mouth, the
corners of the square) the surface is cut away by a trimming mask in texture space
(`mask`), which the renderer discards on.

The error (`measure`) is the distance from each mesh vertex to the nearest point of
the trimmed surface: a dense sampling finds the candidate, Gauss-Newton refines it.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import numpy as np
from PIL import Image, ImageDraw, ImageFilter

from mimika.plugins.nurbs.basis import clamped_uniform_knots
from mimika.plugins.nurbs.fitting import Grid, evaluate, knots_from_density, normals_at, project, solve


@dataclass
class Chart:
    """Samples of one chart: vertices (and polygon centres) with their rescaled UVs."""

    name: str
    vertex: np.ndarray
    """(K,) mesh vertex index of each sample (one per distinct vertex/uv pair)."""
    points: np.ndarray
    """(K, 3) positions."""
    uv: np.ndarray
    """(K, 2) parameters in [0, 1]."""
    centre_points: np.ndarray
    centre_uv: np.ndarray
    polygons: list[np.ndarray]
    """Per polygon, its corners' rows into points/uv (for the mask)."""
    facing: np.ndarray
    """(P, 3) per polygon: the direction S_u x S_v must point for no fold."""
    weight: np.ndarray | None = None
    """(K,) per vertex sample, how much the fit follows it (None: all 1). 0 leaves the surface
    free there, to the smoothness penalty: the insides of the nostrils, a tube curled into a
    patch of the chart a knot span wide, which no bicubic over the chart can follow."""

    pinned: np.ndarray | None = None
    """(K,) bool: vertex samples (and the centres of their polygons) whose parameters stay the
    chart's: parameter correction lets a sample slide to the nearest surface point, which
    leaves a lobe of surface that no sample holds free to hang off the scan (round the nostrils)."""

    def sample_pinned(self) -> np.ndarray:
        """(K + P,) bool: the pinned vertex samples, then the polygon centres with a pinned corner."""
        if self.pinned is None:
            return np.zeros(len(self.points) + len(self.polygons), bool)
        return np.r_[self.pinned, [bool(self.pinned[p].any()) for p in self.polygons]]

    def sample_weights(self) -> np.ndarray:
        """(K + P,) weights of the vertex samples, then of the polygon centres (their corners' mean)."""
        w = np.ones(len(self.points)) if self.weight is None else self.weight
        return np.r_[w, [w[p].mean() for p in self.polygons]]

    def polygon_free(self) -> np.ndarray:
        """(P,) bool: polygons with a corner the fit does not follow (no fold test there)."""
        if self.weight is None:
            return np.zeros(len(self.polygons), bool)
        return np.array([bool(np.any(self.weight[p] < 1.0)) for p in self.polygons])


def make_chart(
    name: str,
    positions: np.ndarray,
    uv: np.ndarray,
    corners_v: list[np.ndarray],
    corners_uv: list[np.ndarray],
    box: tuple[float, float, float, float],
) -> Chart:
    """A chart from polygons given as vertex and uv corner lists; `box` (u0, v0, u1, v1) maps to [0, 1]."""
    u0, v0, u1, v1 = box
    flat_v = np.concatenate(corners_v)
    flat_t = np.concatenate(corners_uv)
    pairs, inverse = np.unique(np.stack([flat_v, flat_t], 1), axis=0, return_inverse=True)
    inverse = inverse.ravel()
    scale = np.array([u1 - u0, v1 - v0])
    params = (uv[pairs[:, 1]] - np.array([u0, v0])) / scale
    points = positions[pairs[:, 0]]
    sizes = np.array([len(c) for c in corners_v])
    starts = np.r_[0, np.cumsum(sizes)[:-1]]
    polygons = [inverse[s : s + k] for s, k in zip(starts, sizes, strict=True)]
    centre_points = np.array([points[p].mean(0) for p in polygons])
    centre_uv = np.array([params[p].mean(0) for p in polygons])
    facing = np.empty((len(polygons), 3))
    for k, p in enumerate(polygons):
        a, b, c = p[0], p[1], p[2]
        n3 = np.cross(points[b] - points[a], points[c] - points[a])
        e1, e2 = params[b] - params[a], params[c] - params[a]
        facing[k] = n3 * np.sign(e1[0] * e2[1] - e1[1] * e2[0])
    return Chart(name, pairs[:, 0], points, params, centre_points, centre_uv, polygons, facing)


def chart_mask(chart: Chart, size: int, grow: int = 2) -> np.ndarray:
    """(size, size) bool image in texture space, row 0 at v = 1: True where the chart has
    polygons, grown by `grow` texels so that neighbouring charts overlap instead of cracking."""
    image = Image.new("L", (size, size), 0)
    draw = ImageDraw.Draw(image)
    for poly in chart.polygons:
        xy = [(float(u * size), float((1.0 - v) * size)) for u, v in chart.uv[poly]]
        draw.polygon(xy, fill=255)
    if grow:
        image = image.filter(ImageFilter.MaxFilter(2 * grow + 1))
    return np.asarray(image) > 127


@dataclass
class ChartFit:
    grid: Grid
    net: np.ndarray
    u: np.ndarray
    v: np.ndarray
    """Corrected parameters of the vertex samples and then of the polygon centres."""


def fit_chart(
    chart: Chart,
    shape: tuple[int, int],
    smooth: float = 1e-4,
    rounds: int = 5,
    adapt: float = 1.0,
    fold_weight: float = 4e-6,
) -> ChartFit:
    """Least squares, then `rounds` of parameter correction; knots follow the residual until
    the last two rounds (which keep the knots and only refine)."""
    n, m = shape
    grid = Grid(clamped_uniform_knots(n, 3), clamped_uniform_knots(m, 3))
    targets = np.vstack([chart.points, chart.centre_points])
    u = np.r_[chart.uv[:, 0], chart.centre_uv[:, 0]]
    v = np.r_[chart.uv[:, 1], chart.centre_uv[:, 1]]
    lam = smooth * len(targets) / (n * m)
    net = np.zeros((n, m, 3)) + targets.mean(0)
    sample = chart.sample_weights()
    index, value, _, _ = grid.basis(u, v)
    net = solve(grid, index, value, targets, lam, net, iterations=600, weights=sample)
    k = len(chart.points)
    pinned = chart.sample_pinned()
    u_chart, v_chart = u.copy(), v.copy()
    for r in range(rounds):
        u, v, dist = project(grid, net, targets, u, v)
        u[pinned], v[pinned] = u_chart[pinned], v_chart[pinned]
        if r < rounds - 2 and adapt > 0:
            # knots go where the residual is, and where the surface folds (it needs them most)
            n_c = normals_at(grid, net, u[k:], v[k:])
            folded = (np.einsum("kc,kc->k", n_c, chart.facing) <= 0.0) & ~chart.polygon_free()
            weight = sample * dist**2
            weight[k:] += folded * fold_weight
            grid, net = _move_knots(grid, net, u, v, weight, adapt)
        index, value, _, _ = grid.basis(u, v)
        net = solve(grid, index, value, targets, lam, net, iterations=300, weights=sample)
    u, v, _ = project(grid, net, targets, u, v)
    u[pinned], v[pinned] = u_chart[pinned], v_chart[pinned]
    return ChartFit(grid, net, u, v)


def _move_knots(
    grid: Grid, net: np.ndarray, u: np.ndarray, v: np.ndarray, weight: np.ndarray, adapt: float
) -> tuple[Grid, np.ndarray]:
    """New knots denser where `weight` (squared residual, folds) is, and the surface carried onto them."""
    bins = 200
    density = []
    for par in (u, v):
        counts = np.bincount(np.minimum((par * bins).astype(int), bins - 1), weights=weight, minlength=bins)
        h = np.convolve(counts, np.ones(9) / 9, mode="same")
        density.append(1.0 + adapt * np.sqrt(h / max(h.mean(), 1e-30)))
    n, m = grid.shape
    new = Grid(knots_from_density(density[0], n), knots_from_density(density[1], m))
    gu, gv = np.meshgrid(np.linspace(0, 1, 150), np.linspace(0, 1, 150), indexing="ij")
    samples = evaluate(grid, net, gu.ravel(), gv.ravel())[0]
    index, value, _, _ = new.basis(gu.ravel(), gv.ravel())
    return new, solve(new, index, value, samples, 1e-6, net, iterations=200)


def measure(chart: Chart, fit: ChartFit, mask: np.ndarray, dense: int = 240) -> np.ndarray:
    """Distance (K,) from each vertex sample to the nearest point of the trimmed surface."""
    k = len(chart.points)
    grid_u, grid_v = np.meshgrid(np.linspace(0, 1, dense), np.linspace(0, 1, dense), indexing="ij")
    gu, gv = grid_u.ravel(), grid_v.ravel()
    keep = _inside(mask, gu, gv)
    gu, gv = gu[keep], gv[keep]
    samples = evaluate(fit.grid, fit.net, gu, gv)[0]
    best = np.empty(k, int)
    sq = np.sum(samples**2, 1)
    for start in range(0, k, 512):
        p = chart.points[start : start + 512]
        d2 = sq[None, :] - 2.0 * p @ samples.T
        best[start : start + 512] = np.argmin(d2, axis=1)
    results = []
    for u0, v0 in ((fit.u[:k], fit.v[:k]), (gu[best], gv[best])):
        u, v, dist = project(fit.grid, fit.net, chart.points, u0, v0, steps=8)
        dist = np.where(_inside(mask, u, v), dist, np.inf)
        results.append(dist)
    coarse = np.linalg.norm(chart.points - samples[best], axis=1)
    return np.minimum(np.minimum(results[0], results[1]), coarse)


def trim_folds(chart: Chart, fit: ChartFit, mask: np.ndarray, test: int = 512) -> tuple[np.ndarray, int, int]:
    """The mask less where the fitted surface folds over (its normal opposes the mesh's).

    Where the mesh curls tighter than the knots can follow (the inner margins of the
    lids, the insides of the nostrils) a bicubic surface over the chart folds; those
    texels (grown by one) are cut away like the holes. Returns the new mask and how
    many test texels folded, and how many of them the trimmed mask still shows (0 means no fold)."""
    ids = Image.new("I", (test, test), 0)
    draw = ImageDraw.Draw(ids)
    for k, poly in enumerate(chart.polygons):
        xy = [(float(u * test), float((1.0 - v) * test)) for u, v in chart.uv[poly]]
        draw.polygon(xy, fill=k + 1)
    index = np.asarray(ids, dtype=np.int64)
    free = np.r_[False, chart.polygon_free()]
    index = np.where(free[index], 0, index)  # the surface is not asked to follow those polygons
    rows, cols = np.nonzero(index)
    u = (cols + 0.5) / test
    v = 1.0 - (rows + 0.5) / test
    bad = np.zeros((test, test), bool)
    for start in range(0, len(u), 65536):
        part = slice(start, start + 65536)
        n = normals_at(fit.grid, fit.net, u[part], v[part])
        facing = chart.facing[index[rows[part], cols[part]] - 1]
        bad[rows[part], cols[part]] = np.einsum("kc,kc->k", n, facing) <= 0.0
    count = int(bad.sum())
    grown = Image.fromarray((bad * 255).astype(np.uint8)).filter(ImageFilter.MaxFilter(3))
    scale = mask.shape[0] // test
    big = (
        np.repeat(np.repeat(np.asarray(grown) > 127, scale, 0), scale, 1)
        if scale > 1
        else np.asarray(grown) > 127
    )
    final = mask & ~big
    remaining = int(np.sum(bad & final[scale // 2 :: scale, scale // 2 :: scale]))
    return final, count, remaining


def _inside(mask: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    size = mask.shape[0]
    col = np.clip((u * size).astype(int), 0, size - 1)
    row = np.clip(((1.0 - v) * size).astype(int), 0, size - 1)
    return mask[row, col]


def folds(chart: Chart, fit: ChartFit) -> int:
    """Polygons whose fitted surface normal opposes the mesh's (a fold of the parametrisation)."""
    k = len(chart.points)
    normals = normals_at(fit.grid, fit.net, fit.u[k:], fit.v[k:])
    return int(np.sum((np.einsum("kc,kc->k", normals, chart.facing) < 0) & ~chart.polygon_free()))


def fit_displacement(
    chart: Chart,
    fit: ChartFit,
    delta: np.ndarray,
    tolerance: float,
    moved_threshold: float = 1e-4,
    smooth: float = 1e-2,
    metric: bool = False,
) -> tuple[np.ndarray, np.ndarray, float]:
    """The sparsest control displacement (flat indices, (k, 3) deltas) reproducing the vertex
    displacements `delta` (K, 3) within `tolerance` RMS over the vertices it moves (more than
    `moved_threshold`): least squares, then drop the moves below a threshold and refit,
    the threshold found by bisection as the largest whose refit still holds."""
    n, m = fit.grid.shape
    sample = chart.sample_weights()
    moved = (np.linalg.norm(delta, axis=1) > moved_threshold) & (sample[: len(delta)] > 0)
    if not moved.any():
        return np.zeros(0, int), np.zeros((0, 3)), 0.0
    # the polygon centres move by their corners' mean: they hold the surface between vertices
    centre_delta = np.array([delta[p].mean(0) for p in chart.polygons])
    index, value, _, _ = fit.grid.basis(fit.u, fit.v)
    delta_all = np.vstack([delta, centre_delta])
    moved_all = np.r_[moved, np.zeros(len(centre_delta), bool)]
    lam = smooth * len(delta_all) / (n * m)
    free = np.zeros(n * m, bool)
    centre_moved = (np.linalg.norm(centre_delta, axis=1) > moved_threshold) & (sample[len(delta) :] > 0)
    free[np.unique(index[np.r_[moved, centre_moved]].ravel())] = True
    solve_free = partial(_solve_free, fit.grid, index, value, delta_all, lam, weights=sample, metric=metric)
    full = solve_free(np.zeros((n, m, 3)), free, 200)
    size = np.linalg.norm(full.reshape(-1, 3), axis=1)
    thresholds = np.geomspace(2e-5, 2e-2, 24)
    best = (
        np.flatnonzero(free),
        full.reshape(-1, 3)[free].copy(),
        _rms(index, value, full, delta_all, moved_all),
    )
    lo, hi = -1, len(thresholds)  # thresholds[lo] passes (lo = -1: the full solution), [hi] fails
    while hi - lo > 1:
        mid = (lo + hi) // 2
        keep = free & (size > thresholds[mid])
        dc = solve_free(full * keep.reshape(n, m, 1), keep, 80)
        err = _rms(index, value, dc, delta_all, moved_all)
        if err <= tolerance:
            lo = mid
            best = (np.flatnonzero(keep), dc.reshape(-1, 3)[keep].copy(), err)
        else:
            hi = mid
    return best


def fit_dense_displacement(
    chart: Chart, fit: ChartFit, delta: np.ndarray, smooth: float = 1e-2
) -> np.ndarray:
    """Least-squares displacement (n*m, 3) of every control point for vertex displacements
    `delta` (an identity moves the whole head, so nothing is dropped)."""
    n, m = fit.grid.shape
    centre_delta = np.array([delta[p].mean(0) for p in chart.polygons])
    delta_all = np.vstack([delta, centre_delta])
    index, value, _, _ = fit.grid.basis(fit.u, fit.v)
    lam = smooth * len(delta_all) / (n * m)
    start = np.zeros((n, m, 3))
    weights = chart.sample_weights()
    return solve(fit.grid, index, value, delta_all, lam, start, iterations=200, weights=weights).reshape(
        -1, 3
    )


def _solve_free(
    grid: Grid,
    index: np.ndarray,
    value: np.ndarray,
    delta: np.ndarray,
    lam: float,
    start: np.ndarray,
    free: np.ndarray,
    iterations: int,
    weights: np.ndarray,
    metric: bool = False,
) -> np.ndarray:
    """Least squares over the free control points only, on the rows they touch (the others
    cannot change), which makes a local target's refit cheap."""
    rows = np.any(free[index], axis=1)
    return solve(
        grid, index[rows], value[rows], delta[rows], lam, start, iterations=iterations, free=free,
        weights=weights[rows], metric=metric,
    )  # fmt: skip


def _rms(index: np.ndarray, value: np.ndarray, dc: np.ndarray, delta: np.ndarray, moved: np.ndarray) -> float:
    flat = dc.reshape(-1, 3)
    got = np.einsum("kj,kjc->kc", value, flat[index])
    return float(np.sqrt(np.mean(np.sum((got - delta)[moved] ** 2, axis=1))))
