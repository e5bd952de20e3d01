"""Tools for building a head net: a smooth implicit shape, rays onto it, least-squares fits.

Used by tools/build_head.py; kept here so that anyone building another head can
reuse them. The implicit shape is negative inside; primitives are combined with
polynomial smooth minimum/maximum so that the blended surface has no creases.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from mimika.plugins.nurbs.basis import basis_matrices, clamped_uniform_knots, periodic_knots
from mimika.plugins.nurbs.model import Part

Field = Callable[[np.ndarray], np.ndarray]


def smin(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    """Smooth minimum (union) with blend radius k."""
    if k <= 0:
        return np.minimum(a, b)
    h = np.clip(0.5 + 0.5 * (b - a) / k, 0.0, 1.0)
    return b + (a - b) * h - k * h * (1.0 - h)


def smax(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    """Smooth maximum (intersection, or subtraction with -b)."""
    return -smin(-a, -b, k)


def ellipsoid(center: Sequence[float], radii: Sequence[float]) -> Field:
    c, r = np.asarray(center, float), np.asarray(radii, float)

    def field(p: np.ndarray) -> np.ndarray:
        q = (p - c) / r
        return (np.linalg.norm(q, axis=-1) - 1.0) * r.min()

    return field


def capsule(a: Sequence[float], b: Sequence[float], radius: float) -> Field:
    pa, pb = np.asarray(a, float), np.asarray(b, float)
    ab = pb - pa

    def field(p: np.ndarray) -> np.ndarray:
        t = np.clip(((p - pa) @ ab) / (ab @ ab), 0.0, 1.0)
        return np.linalg.norm(p - (pa + t[..., None] * ab), axis=-1) - radius

    return field


def neck(center_xz: Sequence[float], radius: Callable[[np.ndarray], np.ndarray], top: float) -> Field:
    """A vertical tube, open downwards, whose radius may vary with height, capped at `top`."""
    cx, cz = center_xz

    def field(p: np.ndarray) -> np.ndarray:
        radial = np.hypot(p[..., 0] - cx, p[..., 2] - cz) - radius(p[..., 1])
        return np.maximum(radial, p[..., 1] - top)

    return field


@dataclass(frozen=True)
class Feature:
    """One primitive and how it joins the shape: "add" (smooth union) or "carve"."""

    field: Field
    op: str = "add"
    blend: float = 0.01


def combine(features: Sequence[Feature]) -> Field:
    def field(p: np.ndarray) -> np.ndarray:
        value = features[0].field(p)
        for f in features[1:]:
            other = f.field(p)
            value = smin(value, other, f.blend) if f.op == "add" else smax(value, -other, f.blend)
        return value

    return field


def cast_rays(
    shape: Field, origin: np.ndarray, directions: np.ndarray, reach: float, steps: int = 160
) -> np.ndarray:
    """Distance along each unit direction to the shape's outermost crossing (bisection refined)."""
    d = directions.reshape(-1, 3)
    s = np.linspace(0.0, reach, steps)
    values = shape(origin + d[:, None, :] * s[None, :, None])  # (K, steps)
    inside = values < 0
    # last inside sample before the outside
    last = steps - 1 - np.argmax(inside[:, ::-1], axis=1)
    last = np.clip(last, 0, steps - 2)
    lo, hi = s[last], s[last + 1]
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        in_mid = shape(origin + d * mid[:, None]) < 0
        lo = np.where(in_mid, mid, lo)
        hi = np.where(in_mid, hi, mid)
    return (0.5 * (lo + hi)).reshape(directions.shape[:-1])


def surface_point(shape: Field, origin: np.ndarray, directions: np.ndarray, reach: float) -> np.ndarray:
    d = directions / np.linalg.norm(directions, axis=-1, keepdims=True)
    return origin + d * cast_rays(shape, origin, d, reach)[..., None]


def shape_normal(shape: Field, p: np.ndarray, eps: float = 1e-4) -> np.ndarray:
    g = np.stack(
        [shape(p + e) - shape(p - e) for e in np.eye(3) * eps],
        axis=-1,
    )
    return g / np.linalg.norm(g, axis=-1, keepdims=True)


# -- least-squares fits with fixed knots -----------------------------------------------


def fit_open(
    params: np.ndarray, samples: np.ndarray, count: int, degree: int, smooth: float = 1e-6
) -> np.ndarray:
    """Control points (count, D) of a clamped uniform B-spline through samples (K, D) at params in [0, 1].

    A small second-difference penalty keeps unevenly covered spans from wiggling;
    the end points are interpolated exactly (clamped knots, first and last rows fixed).
    """
    knots = clamped_uniform_knots(count, degree)
    b, _ = basis_matrices(knots, degree, count, np.clip(params, 0.0, 1.0))
    return _solve(b, samples, count, smooth, fix_ends=True)


def fit_periodic(
    params: np.ndarray, samples: np.ndarray, count: int, degree: int, smooth: float = 1e-6
) -> np.ndarray:
    """Control points (count, D) of a uniform periodic B-spline on [0, 1) through samples."""
    knots = periodic_knots(np.linspace(0.0, 1.0, count + 1), degree)
    b, _ = basis_matrices(knots, degree, count + degree, np.mod(params, 1.0), fold=degree)
    return _solve(b, samples, count, smooth, fix_ends=False, periodic=True)


def _solve(
    b: np.ndarray, samples: np.ndarray, count: int, smooth: float, fix_ends: bool, periodic: bool = False
) -> np.ndarray:
    d2 = np.zeros((count, count))
    for i in range(count):
        if periodic or 1 <= i < count - 1:
            d2[i, (i - 1) % count] += 1
            d2[i, i] -= 2
            d2[i, (i + 1) % count] += 1
    scale = np.trace(b.T @ b) / count
    a = b.T @ b + smooth * scale * d2.T @ d2
    rhs = b.T @ samples
    if fix_ends:
        first, last = samples[np.argmin(np.abs(b[:, 0] - 1))], samples[np.argmin(np.abs(b[:, -1] - 1))]
        fixed = {0: first, count - 1: last}
        free = [i for i in range(count) if i not in fixed]
        rhs_f = rhs[free] - sum(a[np.ix_(free, [k])] @ v[None, :] for k, v in fixed.items())
        x = np.empty((count, samples.shape[1]))
        x[free] = np.linalg.solve(a[np.ix_(free, free)], rhs_f)
        for k, v in fixed.items():
            x[k] = v
        return x
    return np.linalg.solve(a, rhs)


# -- closed surfaces round a vertical axis (hair, a bust) ------------------------------


def fit_closed(
    shape: Callable[[np.ndarray, np.ndarray], np.ndarray],
    net: tuple[int, int],
    samples: tuple[int, int] = (4, 4),
) -> np.ndarray:
    """Control points (n, m, 3) of a bicubic surface closed in u (periodic) and clamped in v,
    fitted to shape(u, v) -> points sampled `samples` times per control point: round each
    row, then down each column (the tensor-product least squares)."""
    n, m = net
    su, sv = samples[0] * n, samples[1] * m
    u, v = np.meshgrid(np.arange(su) / su, np.linspace(0, 1, sv), indexing="ij")
    points = shape(u, v)
    rows = np.stack([fit_periodic(u[:, j], points[:, j], n, 3) for j in range(sv)], 1)  # (n, sv, 3)
    return np.stack([fit_open(v[0], rows[i], m, 3) for i in range(n)])


def closed_static_part(name: str, net: np.ndarray, **fields: object) -> Part:
    """A part of kind "static" for a net from fit_closed (uniform weights, uniform periodic
    knots round, clamped down); `fields`: Part's texture, colour, material and params."""
    n, m = net.shape[:2]
    return Part(
        name, "static", net, np.ones((n, m)), np.linspace(0.0, 1.0, n + 1), clamped_uniform_knots(m, 3),
        3, 3, closed_u=True, **fields,  # type: ignore[arg-type]
    )  # fmt: skip
