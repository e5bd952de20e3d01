"""The per-frame tessellator: basis matrices fixed, control net posed, vertices out.

Why it is fast (DESIGN.md field notes): the basis and first-derivative matrices at
the tessellation parameters are computed once; a frame is three matrix products
into preallocated buffers, then the rational quotient, the cross product and the
normalisation, done component by component with `out=` so that nothing is
allocated, written straight into the (N, 6) float32 layout the renderer uploads.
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
    ) -> None:
        self.dtype = np.dtype(dtype)
        self.nu, self.n = bu.shape
        self.nv, self.m = bv.shape
        nu, nv, n, m = self.nu, self.nv, self.n, self.m
        self.buu = np.ascontiguousarray(np.vstack([bu, dbu]), dtype=self.dtype)  # (2nu, n)
        self.bu = self.buu[:nu]
        self.bvv = np.ascontiguousarray(np.vstack([bv, dbv]), dtype=self.dtype)  # (2nv, m)
        self.base_points = np.asarray(control_points, dtype=np.float64)
        self.base_weights = np.asarray(weights, dtype=np.float64)
        self.rational = not np.all(self.base_weights == 1.0)
        # buffers
        self._h = np.empty((m, n, 4), self.dtype)  # net, v-major so the first product is one GEMM
        self._t = np.empty((2 * nv, n * 4), self.dtype)
        self._t0 = np.empty((n, nv, 4), self.dtype)
        self._t1 = np.empty((n, nv, 4), self.dtype)
        self._ssu = np.empty((2 * nu, nv * 4), self.dtype)
        self._sv = np.empty((nu, nv * 4), self.dtype)
        shape = (nu, nv)
        self._inv_w = np.empty(shape, self.dtype)
        self._tu = np.empty((3, *shape), self.dtype)
        self._tv = np.empty((3, *shape), self.dtype)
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
        h = self._h
        pts = points.transpose(1, 0, 2)
        if weights is None or (not self.rational and weights is self.base_weights):
            h[..., :3] = pts
            h[..., 3] = 1.0
        else:
            w = weights.T
            np.multiply(pts, w[..., None], out=h[..., :3], casting="unsafe")
            h[..., 3] = w

    def _find_degenerate(self) -> None:
        """Vertices where a tangent vanishes (a pole) take the normal of their v-neighbour."""
        self.evaluate()
        tu = np.linalg.norm(self._tu.astype(np.float64), axis=0).ravel()
        tv = np.linalg.norm(self._tv.astype(np.float64), axis=0).ravel()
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
        nu, nv, n, m = self.nu, self.nv, self.n, self.m
        if control_points is not None or weights is not None:
            pts = self.base_points if control_points is None else control_points
            self._set_net(pts, self.base_weights if weights is None else weights)
        if out is None:
            out = np.empty((nu * nv, 6), self.dtype)
        # contract v (the first GEMM), then u for the point, its u- and v-derivatives
        np.matmul(self.bvv, self._h.reshape(m, n * 4), out=self._t)
        t = self._t.reshape(2 * nv, n, 4)
        np.copyto(self._t0, t[:nv].transpose(1, 0, 2))
        np.copyto(self._t1, t[nv:].transpose(1, 0, 2))
        np.matmul(self.buu, self._t0.reshape(n, nv * 4), out=self._ssu)
        np.matmul(self.bu, self._t1.reshape(n, nv * 4), out=self._sv)
        s = self._ssu[:nu].reshape(nu, nv, 4)
        su = self._ssu[nu:].reshape(nu, nv, 4)
        sv = self._sv.reshape(nu, nv, 4)
        grid = out.reshape(nu, nv, 6)
        inv_w, tu, tv, tmp, length = self._inv_w, self._tu, self._tv, self._tmp, self._len
        np.reciprocal(s[..., 3], out=inv_w)
        for c in range(3):
            p = grid[..., c]
            np.multiply(s[..., c], inv_w, out=p)
            np.multiply(p, su[..., 3], out=tmp)
            np.subtract(su[..., c], tmp, out=tu[c])
            np.multiply(p, sv[..., 3], out=tmp)
            np.subtract(sv[..., c], tmp, out=tv[c])
        nx, ny, nz = grid[..., 3], grid[..., 4], grid[..., 5]
        np.multiply(tu[1], tv[2], out=nx)
        np.multiply(tu[2], tv[1], out=tmp)
        nx -= tmp
        np.multiply(tu[2], tv[0], out=ny)
        np.multiply(tu[0], tv[2], out=tmp)
        ny -= tmp
        np.multiply(tu[0], tv[1], out=nz)
        np.multiply(tu[1], tv[0], out=tmp)
        nz -= tmp
        np.multiply(nx, nx, out=length)
        np.multiply(ny, ny, out=tmp)
        length += tmp
        np.multiply(nz, nz, out=tmp)
        length += tmp
        np.sqrt(length, out=length)
        np.maximum(length, np.finfo(self.dtype).tiny, out=length)
        np.reciprocal(length, out=length)
        nx *= length
        ny *= length
        nz *= length
        if self._fix_dst is not None:
            out[self._fix_dst, 3:] = out[self._fix_src, 3:]
        return out
