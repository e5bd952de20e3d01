"""Exact rational NURBS primitives (the eyes) and shell patches (the eyelids)."""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import numpy as np

from .surface import NurbsSurface

PIVOT = np.array([0.0, -0.11, -0.01])
"""The point the head sways and turns about: the top of the neck."""

_CIRCLE_KNOTS = np.array([0, 0, 0, 0.25, 0.25, 0.5, 0.5, 0.75, 0.75, 1, 1, 1], float)
_HALF_KNOTS = np.array([0, 0, 0, 0.5, 0.5, 1, 1, 1], float)
_R2 = np.sqrt(0.5)


def _circle() -> tuple[np.ndarray, np.ndarray]:
    """9 control points (cos, sin) and weights of the rational quadratic unit circle."""
    angles = np.linspace(0.0, 2 * np.pi, 9)
    pts = np.stack([np.cos(angles), np.sin(angles)], 1)
    w = np.ones(9)
    w[1::2] = _R2
    pts[1::2] /= _R2  # corner points of the control square
    return pts, w


def _half_circle() -> tuple[np.ndarray, np.ndarray]:
    """5 control points from -90 to +90 degrees (cos, sin) and weights."""
    angles = np.linspace(-np.pi / 2, np.pi / 2, 5)
    pts = np.stack([np.cos(angles), np.sin(angles)], 1)
    w = np.ones(5)
    w[1::2] = _R2
    pts[1::2] /= _R2
    return pts, w


def sphere_net(center: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Control points (9, 5, 3) and weights of an exact sphere with its poles on the x axis.

    u runs round the x axis, v from the +x pole to the -x pole; S_u x S_v points out.
    The poles sit at the sides, where an eye is hidden in its socket.
    """
    circle, wc = _circle()
    half, wh = _half_circle()
    pts = np.empty((9, 5, 3))
    pts[..., 0] = half[None, :, 1]
    pts[..., 1] = circle[:, None, 0] * half[None, :, 0]
    pts[..., 2] = circle[:, None, 1] * half[None, :, 0]
    return np.asarray(center) + radius * pts, wc[:, None] * wh[None, :]


def sphere(center: np.ndarray, radius: float) -> NurbsSurface:
    pts, w = sphere_net(center, radius)
    return NurbsSurface(pts, w, _CIRCLE_KNOTS, _HALF_KNOTS, 2, 2)


SPHERE_KNOTS = (_CIRCLE_KNOTS, _HALF_KNOTS)


@lru_cache(maxsize=8)
def _fit_operators(na: int, ne: int, samples: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares operators from a (samples*na, samples*ne) grid to a cubic (na, ne) net."""
    from .basis import basis_matrices, clamped_uniform_knots

    ops = []
    for count in (na, ne):
        b, _ = basis_matrices(clamped_uniform_knots(count, 3), 3, count, np.linspace(0, 1, samples * count))
        ops.append(np.linalg.pinv(b))
    return ops[0], ops[1]


def shell_net(
    center: np.ndarray,
    radius: float,
    azimuth: tuple[float, float],
    elevation: tuple[float, float],
    shape: tuple[int, int] = (6, 4),
) -> np.ndarray:
    """Control points (na, ne, 3) of a bicubic patch fitted to a sphere patch round `center`.

    Azimuth turns about +y (0 = +z, positive toward +x), elevation rises from the xz
    plane (radians). The fit (two small precomputed matrix products) keeps the patch
    within about 0.1% of `radius`, so an eyelid never cuts into its eye.
    """
    na, ne = shape
    lu, lv = _fit_operators(na, ne)
    a = np.linspace(*azimuth, lu.shape[1])
    e = np.linspace(*elevation, lv.shape[1])
    a, e = np.meshgrid(a, e, indexing="ij")
    pts = radius * np.stack([np.sin(a) * np.cos(e), np.sin(e), np.cos(a) * np.cos(e)], -1)
    net = np.matmul(lv, np.tensordot(lu, pts, axes=(1, 0)))  # (na, ne, 3), two small products
    return np.asarray(center) + net


def lid_net(params: dict, margin_degrees: float) -> np.ndarray:
    """An eyelid's control points with its margin at `margin_degrees` of elevation round its eye.

    Upper lids run from the margin up to `far` (hidden under the brow), lower lids from
    `far` up to the margin, so that S_u x S_v points away from the eye in both.
    """
    far = params["far"]
    elevation = (margin_degrees, far) if params["side"] == "upper" else (far, margin_degrees)
    return shell_net(
        np.asarray(params["centre"]),
        params["radius"],
        tuple(np.radians(params["azimuth"])),
        tuple(np.radians(elevation)),
        tuple(params["shape"]),
    )


def rotation(axis: Sequence[float], angle: float) -> np.ndarray:
    """3x3 rotation matrix about a unit axis (Rodrigues)."""
    k = np.asarray(axis, float)
    k = k / np.linalg.norm(k)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * kx + (1 - np.cos(angle)) * (kx @ kx)
