"""A NURBS surface (paper eq. 1) with three evaluation methods and uniform tessellation.

Public API, usable without the rest of Mimika::

    s = NurbsSurface(points, weights, knots_u, knots_v, degree_u=3, degree_v=3, closed_u=True)
    p, n = s.evaluate(u, v)                 # points and unit normals at arrays of parameters
    tess = s.tessellate(64, 64)             # uniform grid: points, normals, indices, uv
    fast = s.tessellator(128, 128)          # precomputed basis, posed per frame:
    vertices = fast.evaluate(new_points)    # float32 (nu*nv, 6): xyz + unit normal

Methods (`method=`): "reference" (Cox-de Boor recursion, eq. 2, point by point),
"polynomial" (basis polynomials per knot span with Horner's scheme, eq. 4-9) and
"fast" (the default: basis matrices and matrix products). They agree to rounding.
"fast" pays off on a tessellation (matrices built once, reused every frame); at
scattered parameters "polynomial", which touches only the degree+1 non-zero basis
functions, is the cheaper one.

A closed u direction is periodic: `control_points` holds the n distinct columns and
`knots_u` the n + 1 breakpoints of one period (or None for uniform); internally the
first `degree_u` columns are repeated. Normals are S_u x S_v: build nets so that
this points out of the solid; triangles are counter-clockwise seen from that side.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from .basis import (
    basis_matrices,
    check_knots,
    clamped_uniform_knots,
    cox_de_boor,
    cox_de_boor_derivative,
    local_basis,
    periodic_knots,
    polynomial_tables,
)
from .fast import Tessellator

Method = Literal["reference", "polynomial", "fast"]
METHODS: tuple[str, ...] = ("reference", "polynomial", "fast")


@dataclass(frozen=True)
class Tessellation:
    """A uniform tessellation: grid arrays plus the triangles and texture coordinates."""

    points: np.ndarray
    """(nu, nv, 3)."""
    normals: np.ndarray
    """(nu, nv, 3), unit length."""
    indices: np.ndarray
    """uint32 (T, 3) into the flattened grid (vertex i*nv + j)."""
    uv: np.ndarray
    """float32 (nu*nv, 2): the normalised parameters, u across, v along."""


class NurbsSurface:
    """Tensor-product NURBS surface; see the module docstring for the conventions."""

    def __init__(
        self,
        control_points: np.ndarray,
        weights: np.ndarray | None = None,
        knots_u: np.ndarray | None = None,
        knots_v: np.ndarray | None = None,
        degree_u: int = 3,
        degree_v: int = 3,
        closed_u: bool = False,
    ) -> None:
        points = np.asarray(control_points, dtype=np.float64)
        if points.ndim != 3 or points.shape[2] != 3:
            raise ValueError(f"control_points must have shape (n, m, 3), got {points.shape}")
        n, m = points.shape[:2]
        w = np.ones((n, m)) if weights is None else np.asarray(weights, dtype=np.float64)
        if w.shape != (n, m):
            raise ValueError(f"weights must have shape {(n, m)} like the control grid, got {w.shape}")
        if not np.all(np.isfinite(points)):
            raise ValueError("control_points must be finite")
        if not np.all(w > 0):
            raise ValueError(f"weights must all be > 0 (smallest is {w.min():g})")
        self.degree_u, self.degree_v = int(degree_u), int(degree_v)
        for direction, degree, count in (("u", self.degree_u, n), ("v", self.degree_v, m)):
            if not 1 <= degree <= 5:
                raise ValueError(f"degree_{direction} must be 1..5, got {degree}")
            if count <= degree:
                raise ValueError(
                    f"{direction}: {count} control points cannot carry degree {degree} (need > degree)"
                )
        self.closed_u = bool(closed_u)
        self.shape = (n, m)
        self.control_points = points
        self.weights = w
        if self.closed_u:
            p = self.degree_u
            breaks = np.linspace(0.0, 1.0, n + 1) if knots_u is None else np.asarray(knots_u, float)
            if breaks.ndim != 1 or len(breaks) != n + 1:
                raise ValueError(
                    f"closed u: knots_u must be the {n + 1} breakpoints of one period "
                    f"(control columns {n} + 1), got {breaks.shape}"
                )
            if np.any(np.diff(breaks) <= 0) or not np.all(np.isfinite(breaks)):
                raise ValueError("closed u: knots_u breakpoints must be finite and strictly increasing")
            self.knots_u = breaks
            self.ext_knots_u = periodic_knots(breaks, p)
        else:
            ku = clamped_uniform_knots(n, self.degree_u) if knots_u is None else np.asarray(knots_u, float)
            check_knots(ku, self.degree_u, n, "u")
            self.knots_u = self.ext_knots_u = ku
        kv = clamped_uniform_knots(m, self.degree_v) if knots_v is None else np.asarray(knots_v, float)
        check_knots(kv, self.degree_v, m, "v")
        self.knots_v = kv
        self.fold_u = self.degree_u if self.closed_u else 0
        self.count_u = n + self.fold_u
        pu, pv = self.degree_u, self.degree_v
        self.domain_u = (float(self.ext_knots_u[pu]), float(self.ext_knots_u[self.count_u]))
        self.domain_v = (float(kv[pv]), float(kv[m]))
        self._tables_u = polynomial_tables(self.ext_knots_u, pu, self.count_u)
        self._tables_v = polynomial_tables(kv, pv, m)

    # -- helpers -------------------------------------------------------------------

    def homogeneous(self) -> np.ndarray:
        """(n + fold, m, 4) net of (w*x, w*y, w*z, w), periodic columns repeated."""
        h = np.concatenate([self.control_points * self.weights[..., None], self.weights[..., None]], axis=2)
        return np.concatenate([h, h[: self.fold_u]], axis=0) if self.fold_u else h

    def _wrap_u(self, u: np.ndarray) -> np.ndarray:
        a, b = self.domain_u
        if self.closed_u:
            return a + np.mod(u - a, b - a)
        return u

    def _check_params(self, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        u, v = np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float))
        tol = 1e-12
        if not self.closed_u and (u.min() < self.domain_u[0] - tol or u.max() > self.domain_u[1] + tol):
            raise ValueError(f"u outside the domain {self.domain_u}")
        if v.min() < self.domain_v[0] - tol or v.max() > self.domain_v[1] + tol:
            raise ValueError(f"v outside the domain {self.domain_v}")
        u = np.clip(self._wrap_u(u), *self.domain_u)
        return u.ravel(), np.clip(v, *self.domain_v).ravel()

    # -- evaluation ----------------------------------------------------------------

    def evaluate(
        self, u: np.ndarray, v: np.ndarray, method: Method = "fast"
    ) -> tuple[np.ndarray, np.ndarray]:
        """Points and unit normals at parameter arrays u, v (broadcast); shapes (..., 3)."""
        shape = np.broadcast_shapes(np.shape(u), np.shape(v))
        uu, vv = self._check_params(u, v)
        if method == "reference":
            s, su, sv = self._derivs_reference(uu, vv)
        elif method == "polynomial":
            s, su, sv = self._derivs_polynomial(uu, vv)
        elif method == "fast":
            s, su, sv = self._derivs_fast(uu, vv)
        else:
            raise ValueError(f"unknown method '{method}' (choose from {', '.join(METHODS)})")
        points, normals = rational_points_normals(s, su, sv)
        return points.reshape(*shape, 3), normals.reshape(*shape, 3)

    def _derivs_reference(self, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        h = self.homogeneous()
        ku, kv = self.ext_knots_u, self.knots_v
        pu, pv = self.degree_u, self.degree_v
        nu_, nv_ = h.shape[:2]
        out = np.zeros((3, len(u), 4))
        for k, (a, b) in enumerate(zip(u.tolist(), v.tolist(), strict=False)):
            for i in range(nu_):
                bu = cox_de_boor(ku, i, pu, a, self.domain_u[1])
                dbu = cox_de_boor_derivative(ku, i, pu, a, self.domain_u[1])
                if bu == 0.0 and dbu == 0.0:
                    continue
                for j in range(nv_):
                    bv = cox_de_boor(kv, j, pv, b, self.domain_v[1])
                    dbv = cox_de_boor_derivative(kv, j, pv, b, self.domain_v[1])
                    out[0, k] += bu * bv * h[i, j]
                    out[1, k] += dbu * bv * h[i, j]
                    out[2, k] += bu * dbv * h[i, j]
        return out[0], out[1], out[2]

    def _derivs_polynomial(self, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        h = self.homogeneous()
        pu, pv = self.degree_u, self.degree_v
        su_, bu, dbu = local_basis(self.ext_knots_u, pu, self.count_u, u, self._tables_u)
        sv_, bv, dbv = local_basis(self.knots_v, pv, self.shape[1], v, self._tables_v)
        iu = su_[:, None] - pu + np.arange(pu + 1)
        iv = sv_[:, None] - pv + np.arange(pv + 1)
        block = h[iu[:, :, None], iv[:, None, :]]  # (K, pu+1, pv+1, 4)
        s = np.einsum("ki,kj,kijc->kc", bu, bv, block)
        su = np.einsum("ki,kj,kijc->kc", dbu, bv, block)
        sv = np.einsum("ki,kj,kijc->kc", bu, dbv, block)
        return s, su, sv

    def _derivs_fast(
        self, u: np.ndarray, v: np.ndarray, chunk: int = 16384
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Dense basis rows and matrix products, in chunks so that memory stays bounded."""
        n, m = self.shape
        h = self.homogeneous()[:n].reshape(n, m * 4)
        out = np.empty((3, len(u), 4))
        for start in range(0, len(u), chunk):
            part = slice(start, start + chunk)
            bu, dbu = basis_matrices(self.ext_knots_u, self.degree_u, self.count_u, u[part], fold=self.fold_u)
            bv, dbv = basis_matrices(self.knots_v, self.degree_v, m, v[part])
            along_u = (bu @ h).reshape(-1, m, 4)  # contract u first, then v per point
            out[0, part] = np.einsum("kj,kjc->kc", bv, along_u)
            out[1, part] = np.einsum("kj,kjc->kc", bv, (dbu @ h).reshape(-1, m, 4))
            out[2, part] = np.einsum("kj,kjc->kc", dbv, along_u)
        return out[0], out[1], out[2]

    # -- tessellation ----------------------------------------------------------------

    def grid_parameters(self, nu: int, nv: int) -> tuple[np.ndarray, np.ndarray]:
        """The uniform parameters; a closed u direction repeats its first column as its last."""
        if nu < 2 or nv < 2:
            raise ValueError(f"tessellation needs at least 2 x 2 vertices, got {nu} x {nv}")
        return np.linspace(*self.domain_u, nu), np.linspace(*self.domain_v, nv)

    def tessellate(self, nu: int, nv: int, method: Method = "fast") -> Tessellation:
        """Uniform tessellation with nu x nv vertices (equal parameter steps)."""
        us, vs = self.grid_parameters(nu, nv)
        if method == "fast":
            flat = self.tessellator(nu, nv, dtype=np.float64).evaluate()
            points = flat[:, :3].reshape(nu, nv, 3).copy()
            normals = flat[:, 3:].reshape(nu, nv, 3).copy()
        else:
            uu, vv = np.meshgrid(us, vs, indexing="ij")
            points, normals = self.evaluate(uu, vv, method=method)
        return Tessellation(points, normals, grid_indices(nu, nv), grid_uv(nu, nv))

    def tessellator(self, nu: int, nv: int, dtype: type = np.float32) -> Tessellator:
        """A per-frame evaluator with the basis matrices at the uniform parameters precomputed."""
        us, vs = self.grid_parameters(nu, nv)
        bu, dbu = basis_matrices(self.ext_knots_u, self.degree_u, self.count_u, us, fold=self.fold_u)
        bv, dbv = basis_matrices(self.knots_v, self.degree_v, self.shape[1], vs)
        return Tessellator(
            bu, dbu, bv, dbv, self.control_points, self.weights, dtype=dtype, closed_u=self.closed_u
        )


def rational_points_normals(s: np.ndarray, su: np.ndarray, sv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points S/W and unit normals from homogeneous sums and their derivatives (quotient rule).

    The tangent S_u,h/W - P W_u/W has the common factor 1/W, which the normalisation
    drops, so the normal is the unit vector of (S_u,h - P W_u) x (S_v,h - P W_v).
    """
    w = s[:, 3:4]
    points = s[:, :3] / w
    tu = su[:, :3] - points * su[:, 3:4]
    tv = sv[:, :3] - points * sv[:, 3:4]
    normals = np.cross(tu, tv)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return points, normals / np.maximum(length, 1e-300)


def grid_indices(nu: int, nv: int) -> np.ndarray:
    """Two triangles per grid cell, counter-clockwise around S_u x S_v."""
    i, j = np.meshgrid(np.arange(nu - 1), np.arange(nv - 1), indexing="ij")
    a = (i * nv + j).ravel()
    b = a + nv  # (i+1, j)
    c = b + 1  # (i+1, j+1)
    d = a + 1  # (i, j+1)
    return np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]).astype(np.uint32)


def grid_uv(nu: int, nv: int) -> np.ndarray:
    u, v = np.meshgrid(np.linspace(0, 1, nu), np.linspace(0, 1, nv), indexing="ij")
    return np.stack([u.ravel(), v.ravel()], 1).astype(np.float32)
