"""The per-frame tessellator: basis matrices fixed, control net posed, vertices out.

Why it is fast (DESIGN.md field notes): the basis and first-derivative matrices at
the tessellation parameters are computed once; a frame is three matrix products
into preallocated buffers, then the rational quotient, the cross product and the
normalisation, done component by component with `out=` so that nothing is
allocated, written straight into the (N, 6) float32 layout the renderer uploads.
Intermediate arrays are component-planar (contiguous x, y, z planes), so every
elementwise step runs on contiguous memory; only the final write interleaves.
A net whose weights are all 1 is polynomial (W = 1 by partition of unity), so its
frames skip the w component and the quotient.
"""

from __future__ import annotations

import numpy as np


class Tessellator:
    """Evaluates one surface at fixed uniform parameters for any pose of its control net."""

    def __init__(
        self,
        bu: np.ndarray,
        dbu: np.ndarray,
        bv: np.ndarray,
        dbv: np.ndarray,
        control_points: np.ndarray,
        weights: np.ndarray,
        dtype: type = np.float32,
        closed_u: bool = False,
    ) -> None:
        self.dtype = np.dtype(dtype)
        # A closed u direction repeats its first row of vertices as its last. Equal basis
        # rows do not give equal results: a BLAS kernel may order the sums of two rows
        # differently, so the seam is made exact by copying, not by arithmetic.
        self.closed_u = bool(closed_u)
        self.nu, self.n = bu.shape
        self.nv, self.m = bv.shape
        nu, nv, n, m = self.nu, self.nv, self.n, self.m
        self.buu = np.ascontiguousarray(np.vstack([bu, dbu]), dtype=self.dtype)  # (2nu, n)
        self.bu = self.buu[:nu]
        self.bvv = np.ascontiguousarray(np.vstack([bv, dbv]), dtype=self.dtype)  # (2nv, m)
        self.base_points = np.asarray(control_points, dtype=np.float64)
        self.base_weights = np.asarray(weights, dtype=np.float64)
        self.rational = not np.all(self.base_weights == 1.0)
        # A net with all weights 1 is polynomial: W = 1, so the quotient rule drops out and
        # only x, y, z go through the products. Rational nets carry w as a fourth component.
        self.components = c = 4 if self.rational else 3
        self._h = np.empty((m, c * n), self.dtype)  # v-major, component-planar: one GEMM contracts v
        self._t = np.empty((2 * nv, c * n), self.dtype)
        self._t0 = np.empty((c, n, nv), self.dtype)
        self._t1 = np.empty((c, n, nv), self.dtype)
        self._ssu = np.empty((c, 2 * nu, nv), self.dtype)  # point and u-derivative, planar
        self._sv = np.empty((c, nu, nv), self.dtype)
        shape = (nu, nv)
        self._p = np.empty((3, *shape), self.dtype)
        self._tu = np.empty((3, *shape), self.dtype)
        self._tv = np.empty((3, *shape), self.dtype)
        self._n = np.empty((3, *shape), self.dtype)
        self._inv_w = np.empty(shape, self.dtype)
        self._tmp = np.empty(shape, self.dtype)
        self._len = np.empty(shape, self.dtype)
        self._set_net(self.base_points, self.base_weights)
        self._fix_src: np.ndarray | None = None
        self._fix_dst: np.ndarray | None = None
        self._find_degenerate()

    @property
    def vertex_count(self) -> int:
        return self.nu * self.nv

    def _set_net(self, points: np.ndarray, weights: np.ndarray | None) -> None:
        h = self._h.reshape(self.m, self.components, self.n)
        pts = points.transpose(1, 2, 0)  # (m, 3, n)
        if not self.rational:
            if weights is not None and weights is not self.base_weights and not np.all(weights == 1.0):
                raise ValueError("this tessellator was built for a non-rational net; build one with weights")
            h[...] = pts
        else:
            w = (self.base_weights if weights is None else weights).T  # (m, n)
            np.multiply(pts, w[:, None, :], out=h[:, :3], casting="unsafe")
            h[:, 3] = w

    def _find_degenerate(self) -> None:
        """Vertices where a tangent vanishes (a pole) take the normal of their v-neighbour."""
        self.evaluate()
        nu = self.nu
        tu_all = self._tu if self.rational else self._ssu[:3, nu:]
        tv_all = self._tv if self.rational else self._sv[:3]
        tu = np.linalg.norm(tu_all.astype(np.float64), axis=0).ravel()
        tv = np.linalg.norm(tv_all.astype(np.float64), axis=0).ravel()
        bad = np.flatnonzero((tu < 1e-5 * np.median(tu)) | (tv < 1e-5 * np.median(tv)))
        if bad.size:
            j = bad % self.nv
            step = np.where(j < self.nv // 2, 1, -1)
            self._fix_dst, self._fix_src = bad, bad + step
            self.evaluate()

    def evaluate(
        self,
        control_points: np.ndarray | None = None,
        weights: np.ndarray | None = None,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """(nu*nv, 6) positions and unit normals for this control net (the base net if None)."""
        nu, nv, n = self.nu, self.nv, self.n
        if control_points is not None or weights is not None:
            pts = self.base_points if control_points is None else control_points
            self._set_net(pts, self.base_weights if weights is None else weights)
        if out is None:
            out = np.empty((nu * nv, 6), self.dtype)
        # contract v (one GEMM), then u for the point, its u- and v-derivatives (batched per component)
        c = self.components
        np.matmul(self.bvv, self._h, out=self._t)
        t = self._t.reshape(2 * nv, c, n)
        np.copyto(self._t0, t[:nv].transpose(1, 2, 0))
        np.copyto(self._t1, t[nv:].transpose(1, 2, 0))
        np.matmul(self.buu, self._t0, out=self._ssu)
        np.matmul(self.bu, self._t1, out=self._sv)
        s, su, sv = self._ssu[:, :nu], self._ssu[:, nu:], self._sv
        tmp, length = self._tmp, self._len
        if self.rational:
            p, tu, tv, inv_w = self._p, self._tu, self._tv, self._inv_w
            np.reciprocal(s[3], out=inv_w)
            for k in range(3):
                np.multiply(s[k], inv_w, out=p[k])
                np.multiply(p[k], su[3], out=tmp)
                np.subtract(su[k], tmp, out=tu[k])
                np.multiply(p[k], sv[3], out=tmp)
                np.subtract(sv[k], tmp, out=tv[k])
        else:
            p, tu, tv = s, su, sv
        nrm = self._n
        np.multiply(tu[1], tv[2], out=nrm[0])
        np.multiply(tu[2], tv[1], out=tmp)
        nrm[0] -= tmp
        np.multiply(tu[2], tv[0], out=nrm[1])
        np.multiply(tu[0], tv[2], out=tmp)
        nrm[1] -= tmp
        np.multiply(tu[0], tv[1], out=nrm[2])
        np.multiply(tu[1], tv[0], out=tmp)
        nrm[2] -= tmp
        np.multiply(nrm[0], nrm[0], out=length)
        np.multiply(nrm[1], nrm[1], out=tmp)
        length += tmp
        np.multiply(nrm[2], nrm[2], out=tmp)
        length += tmp
        np.sqrt(length, out=length)
        np.maximum(length, np.finfo(self.dtype).tiny, out=length)
        np.reciprocal(length, out=length)
        grid = out.reshape(nu, nv, 6)
        for k in range(3):
            grid[..., k] = p[k]
            np.multiply(nrm[k], length, out=grid[..., 3 + k])
        if self._fix_dst is not None:
            out[self._fix_dst, 3:] = out[self._fix_src, 3:]
        if self.closed_u:
            grid[-1] = grid[0]
        return out
