"""Least-squares fitting of a bicubic B-spline surface to scattered points with parameters.

Used by tools/fit_head.py to fit the ICT face over its own UV charts; numpy only, so
no solver library is needed. The normal equations are solved by conjugate gradients
on the sparse collocation (16 basis values per point), with a small second-difference
penalty that keeps the net smooth where no data constrains it (the trimmed holes and
the corners of a chart). Parameters are corrected by projecting each point onto the
surface (Gauss-Newton), and knots are placed where the residual is, so the measured
error is the distance to the nearest surface point, not the residual at fixed
parameters.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .basis import local_basis, polynomial_tables

DEGREE = 3


@dataclass
class Grid:
    """Knot vectors (clamped, on [0, 1]) of an open bicubic net of n x m control points."""

    knots_u: np.ndarray
    knots_v: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        return len(self.knots_u) - DEGREE - 1, len(self.knots_v) - DEGREE - 1

    def basis(self, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, ...]:
        """Flat control indices (K, 16), values, d/du and d/dv weights (K, 16) at (u, v)."""
        n, m = self.shape
        su, bu, dbu = local_basis(self.knots_u, DEGREE, n, u, polynomial_tables(self.knots_u, DEGREE, n))
        sv, bv, dbv = local_basis(self.knots_v, DEGREE, m, v, polynomial_tables(self.knots_v, DEGREE, m))
        iu = su[:, None] - DEGREE + np.arange(DEGREE + 1)
        iv = sv[:, None] - DEGREE + np.arange(DEGREE + 1)
        index = (iu[:, :, None] * m + iv[:, None, :]).reshape(len(u), -1)
        value = (bu[:, :, None] * bv[:, None, :]).reshape(len(u), -1)
        du = (dbu[:, :, None] * bv[:, None, :]).reshape(len(u), -1)
        dv = (bu[:, :, None] * dbv[:, None, :]).reshape(len(u), -1)
        return index, value, du, dv


def knots_from_density(density: np.ndarray, count: int) -> np.ndarray:
    """Clamped knots for `count` control points whose interior knots sit at equal shares of
    `density` (sampled uniformly on [0, 1]): more knots where the density is high."""
    x = np.linspace(0.0, 1.0, len(density))
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (density[1:] + density[:-1]) * np.diff(x))])
    cdf /= cdf[-1]
    interior = np.interp(np.linspace(0, 1, count - DEGREE + 1)[1:-1], cdf, x)
    return np.concatenate([np.zeros(DEGREE + 1), interior, np.ones(DEGREE + 1)])


def _d2(c: np.ndarray) -> list[np.ndarray]:
    return [np.diff(c, 2, axis=0), np.diff(c, 2, axis=1), np.diff(np.diff(c, axis=0), axis=1)]


def _diff_t(r: np.ndarray, axis: int) -> np.ndarray:
    """The adjoint of np.diff along `axis`."""
    pad = [(0, 0)] * r.ndim
    pad[axis] = (1, 1)
    return -np.diff(np.pad(r, pad), axis=axis)


def _d2_adjoint(parts: list[np.ndarray], shape: tuple[int, ...]) -> np.ndarray:
    """Sum of D^T r for the three difference operators of `_d2` (weights 1, 1, 2)."""
    out = _diff_t(_diff_t(parts[0], 0), 0) + _diff_t(_diff_t(parts[1], 1), 1)
    out += 2.0 * _diff_t(_diff_t(parts[2], 1), 0)
    assert out.shape == shape
    return out


def greville_steps(knots: np.ndarray, count: int) -> np.ndarray:
    """(count - 1,) spacings of a cubic's control points in parameter (their Greville
    abscissae's steps) over their mean: the same all along where knots are even (but at the
    clamped ends, a third and two thirds of the next), smaller where they bunch."""
    greville = np.array([knots[i + 1 : i + DEGREE + 1].mean() for i in range(count)])
    steps = np.diff(greville)
    return steps / steps.mean()


def _d2_metric(c: np.ndarray, ru: np.ndarray, rv: np.ndarray) -> list[np.ndarray]:
    """`_d2` as divided differences over the control points' spacings (ru, rv: greville_steps),
    so a bend costs by its sharpness per unit of parameter, not per control point: rows of
    bunched knots cannot bend more sharply than the rest for the same cost (the terms are not
    weighed by the area a point spans, so bunched rows count a little more in all)."""
    qu = 0.5 * (ru[:-1] + ru[1:])
    qv = 0.5 * (rv[:-1] + rv[1:])
    du = np.diff(c, axis=0) / ru[:, None, None]
    dv = np.diff(c, axis=1) / rv[None, :, None]
    return [
        np.diff(du, axis=0) / qu[:, None, None],
        np.diff(dv, axis=1) / qv[None, :, None],
        np.diff(du, axis=1) / rv[None, :, None],
    ]


def _d2_metric_adjoint(
    parts: list[np.ndarray], ru: np.ndarray, rv: np.ndarray, shape: tuple[int, ...]
) -> np.ndarray:
    qu = 0.5 * (ru[:-1] + ru[1:])
    qv = 0.5 * (rv[:-1] + rv[1:])
    out = _diff_t(_diff_t(parts[0] / qu[:, None, None], 0) / ru[:, None, None], 0)
    out += _diff_t(_diff_t(parts[1] / qv[None, :, None], 1) / rv[None, :, None], 1)
    out += 2.0 * _diff_t(_diff_t(parts[2] / rv[None, :, None], 1) / ru[:, None, None], 0)
    assert out.shape == shape
    return out


def _metric_scale(ru: np.ndarray, rv: np.ndarray) -> np.ndarray:
    """(n, m) about how much more the metric D2 weighs each control point than `_d2` does
    (for the preconditioner): the inverse square of its nearest spacing, squared."""

    def near(r: np.ndarray) -> np.ndarray:
        return 1.0 / np.minimum(np.r_[r[0], r], np.r_[r, r[-1]]) ** 2

    return (0.5 * (near(ru)[:, None] + near(rv)[None, :])) ** 2


def solve(
    grid: Grid,
    index: np.ndarray,
    value: np.ndarray,
    targets: np.ndarray,
    smooth: float,
    start: np.ndarray,
    iterations: int = 400,
    weights: np.ndarray | None = None,
    free: np.ndarray | None = None,
    metric: bool = False,
) -> np.ndarray:
    """Control net (n, m, C) minimising sum w |A c - x|^2 + smooth * |D2 c|^2, by preconditioned CG.

    `free` (n*m,) bool: only those control points change (the others keep `start`).
    `metric`: D2 over the control points' spacing in parameter, not their count, so rows of
    bunched knots cannot bend more sharply than the rest (a fitted face's targets: their
    index-space smoothing let the cheeks crease along the knots bunched for the nostrils)."""
    n, m = grid.shape
    size = n * m
    w = np.ones(len(targets)) if weights is None else weights
    wv = value * w[:, None]
    flat_index = index.ravel()
    ru, rv = greville_steps(grid.knots_u, n), greville_steps(grid.knots_v, m)

    def regulariser(c: np.ndarray) -> np.ndarray:
        shape = (n, m, c.shape[-1])
        if metric:
            return _d2_metric_adjoint(_d2_metric(c, ru, rv), ru, rv, shape)
        return _d2_adjoint(_d2(c), shape)

    def normal(c: np.ndarray) -> np.ndarray:
        flat = c.reshape(size, -1)
        ac = np.einsum("kj,kjc->kc", value, flat[index])
        out = _scatter(flat_index, wv, ac, size)
        reg = regulariser(c.reshape(n, m, -1)).reshape(size, -1)
        return out + smooth * reg

    rhs = _scatter(flat_index, wv, targets, size)
    diag = np.bincount(flat_index, weights=(wv * value).ravel(), minlength=size) + smooth * 20.0 * (
        _metric_scale(ru, rv).ravel() if metric else 1.0
    )
    inv = 1.0 / diag[:, None]
    if free is not None:
        inv = inv * free[:, None]
    x = start.reshape(size, -1).copy()
    r = rhs - normal(x)
    z = inv * r
    p = z.copy()
    rz = np.sum(r * z, axis=0)
    for _ in range(iterations):
        ap = normal(p)
        alpha = rz / np.maximum(np.sum(p * ap, axis=0), 1e-300)
        x += alpha * p
        r -= alpha * ap
        z = inv * r
        rz_new = np.sum(r * z, axis=0)
        p = z + (rz_new / np.maximum(rz, 1e-300)) * p
        rz = rz_new
    return x.reshape(n, m, -1)


def _scatter(flat_index: np.ndarray, wv: np.ndarray, rows: np.ndarray, size: int) -> np.ndarray:
    """A^T (w * rows): each point's row spread over its 16 control points."""
    out = np.empty((size, rows.shape[1]))
    for c in range(rows.shape[1]):
        out[:, c] = np.bincount(flat_index, weights=(wv * rows[:, c : c + 1]).ravel(), minlength=size)
    return out


def evaluate(grid: Grid, net: np.ndarray, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, ...]:
    """Points, d/du and d/dv (K, 3) of the net at scattered (u, v)."""
    index, value, du, dv = grid.basis(u, v)
    flat = net.reshape(-1, net.shape[-1])[index]
    return (
        np.einsum("kj,kjc->kc", value, flat),
        np.einsum("kj,kjc->kc", du, flat),
        np.einsum("kj,kjc->kc", dv, flat),
    )


def project(
    grid: Grid, net: np.ndarray, points: np.ndarray, u: np.ndarray, v: np.ndarray, steps: int = 6
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest surface parameters to `points` by damped Gauss-Newton from (u, v); and distances."""
    u, v = u.copy(), v.copy()
    for _ in range(steps):
        s, su, sv = evaluate(grid, net, u, v)
        r = points - s
        a = np.einsum("kc,kc->k", su, su)
        b = np.einsum("kc,kc->k", su, sv)
        c = np.einsum("kc,kc->k", sv, sv)
        gu = np.einsum("kc,kc->k", su, r)
        gv = np.einsum("kc,kc->k", sv, r)
        det = a * c - b * b
        ok = det > 1e-18 * (a * c + 1e-30)
        du = np.where(ok, (c * gu - b * gv) / np.where(ok, det, 1.0), 0.0)
        dv = np.where(ok, (a * gv - b * gu) / np.where(ok, det, 1.0), 0.0)
        limit = 0.02
        scale = np.minimum(1.0, limit / np.maximum(np.hypot(du, dv), 1e-30))
        u = np.clip(u + scale * du, 0.0, 1.0)
        v = np.clip(v + scale * dv, 0.0, 1.0)
    s = evaluate(grid, net, u, v)[0]
    return u, v, np.linalg.norm(points - s, axis=1)


def normals_at(grid: Grid, net: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Unit S_u x S_v at scattered parameters."""
    _, su, sv = evaluate(grid, net, u, v)
    n = np.cross(su, sv)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
