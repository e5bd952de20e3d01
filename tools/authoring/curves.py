"""The paper's vertical curves: from inside the mouth, over the lips and the face, to the neck.

Given a smooth solid (tools/authoring/shaping.py) and a few facts about the mouth, a
head net is made in two steps:

1. For many angles round the mouth, a curve runs from the innermost lip ring out
   over the lip rings to the lip border, then across the solid to the ring at the
   base of the neck. The face part walks a straight line in a stereographic chart
   of directions seen from a centre inside the head (the straight-down direction at
   infinity), so neighbouring curves fan out smoothly over the skull.
2. Each curve is fitted by a clamped B-spline in v, then each row of those control
   points by a periodic B-spline in u: least squares with fixed knots and a small
   second-difference penalty.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .shaping import Field, fit_open, fit_periodic, surface_point

LipRow = tuple[float, float, float, float | None]
"""Half width, half height above and below the lip line, depth from the mouth (None: on the solid)."""


@dataclass(frozen=True)
class CurveLayout:
    net: tuple[int, int]
    """Control points round the mouth (closed u) and from the mouth to the neck (v)."""
    degree: int
    centre: np.ndarray
    """Rays to the solid start here; the solid must be star-shaped from it."""
    neck_base: float
    neck_radius: Callable[[np.ndarray], np.ndarray]
    mouth: np.ndarray
    """Front of the closed lips at the centre."""
    lip_rows: Sequence[LipRow]
    """From the inner lining to the lip border (the last row lies on the solid)."""
    arch: float
    """The lips wrap round the teeth: depth -arch * x^2."""
    u_density: tuple[float, float, float]
    """Relative density of curves over the top, at the sides and under the chin."""
    face_spacing: float
    lip_share: float
    """Fraction of v on the lips."""
    log_share: float
    """Of the rest, this much spaced like log(1 + s / face_spacing), the remainder evenly."""
    smooth_u: float = 1e-6
    smooth_v: float = 1e-5


def to_chart(d: np.ndarray) -> np.ndarray:
    """Stereographic chart of directions, the straight-down direction at infinity."""
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    return d[..., [0, 2]] / (1.0 + d[..., 1:2])


def from_chart(c: np.ndarray) -> np.ndarray:
    rho2 = (c**2).sum(-1, keepdims=True)
    return np.concatenate([2 * c[..., :1], 1 - rho2, 2 * c[..., 1:]], -1) / (1 + rho2)


def lip_ring(
    layout: CurveLayout, row: LipRow, psi: np.ndarray, depth: np.ndarray | None = None
) -> np.ndarray:
    a, bu, bd, dz = row
    x = a * np.cos(psi)
    s = np.sin(psi)
    y = layout.mouth[1] + np.where(s > 0, bu, bd) * s
    z = layout.mouth[2] + (dz if depth is None else depth) - layout.arch * x**2
    return np.stack([x, y, z], -1)


def curve_angles(layout: CurveLayout, count: int) -> np.ndarray:
    """Ray angles round the mouth (radians, 0 = +x, pi/2 = up), clockwise from the top.

    Spaced by `u_density`: many curves over the nose and crown (the curves going up
    cover the whole skull), a fair number over the cheeks and ears, few under the chin.
    Clockwise seen from the front, so that S_u x S_v points out of the head.
    """
    theta = np.linspace(np.pi / 2, np.pi / 2 - 2 * np.pi, 4001)
    top, sides, base = layout.u_density
    density = base + sides * np.cos(theta) ** 2 + top * np.exp(-(((theta - np.pi / 2) / 0.45) ** 2))
    density += top * np.exp(-(((theta + 3 * np.pi / 2) / 0.45) ** 2))  # the top again, at the end
    cumulative = np.r_[0, np.cumsum(0.5 * (density[1:] + density[:-1]))]
    return np.interp(np.arange(count) / count, cumulative / cumulative[-1], theta)


def build_curves(
    layout: CurveLayout, shape: Field, count: int, samples: int = 220
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """For each of `count` angles, the curve's sample points and their v parameters."""
    centre, mouth = layout.centre, layout.mouth
    psi = curve_angles(layout, count)
    border_guess = lip_ring(layout, layout.lip_rows[-1], psi, depth=np.zeros(count))
    border = surface_point(shape, centre, border_guess - centre, 0.3)
    mouth_chart = to_chart(mouth - centre)
    rn = layout.neck_radius(np.array(layout.neck_base))
    neck_chart_radius = float(np.linalg.norm(to_chart(np.array([rn, layout.neck_base - centre[1], 0.0]))))
    share, spacing = layout.lip_share, layout.face_spacing
    curves, params = [], []
    for k in range(count):
        b = to_chart(border[k] - centre)
        d = b - mouth_chart
        d /= np.linalg.norm(d)
        # distance from the mouth's chart point along d to the neck circle
        pb = mouth_chart @ d
        t_end = -pb + np.sqrt(pb**2 - mouth_chart @ mouth_chart + neck_chart_radius**2)
        t_start = float((b - mouth_chart) @ d)
        t = t_start + (t_end - t_start) * np.linspace(0, 1, samples) ** 1.6
        face = surface_point(shape, centre, from_chart(mouth_chart + t[:, None] * d), 0.35)
        face[0] = border[k]
        lips = lip_polyline(layout, psi[k], border[k])
        s_face = np.r_[0, np.cumsum(np.linalg.norm(np.diff(face, axis=0), axis=1))]
        log_part = np.log1p(s_face / spacing) / np.log1p(s_face[-1] / spacing)
        even_part = s_face / s_face[-1]
        v_face = share + (1 - share) * (layout.log_share * log_part + (1 - layout.log_share) * even_part)
        s_lip = np.r_[0, np.cumsum(np.linalg.norm(np.diff(lips, axis=0), axis=1))]
        v_lip = share * s_lip / s_lip[-1]
        curves.append(np.concatenate([lips[:-1], face]))
        params.append(np.concatenate([v_lip[:-1], v_face]))
    return curves, params


def lip_polyline(layout: CurveLayout, psi: float, border: np.ndarray, per_row: int = 12) -> np.ndarray:
    """Dense points through the lip rings (Catmull-Rom), ending on the border point."""
    rows = [lip_ring(layout, r, np.array([psi]))[0] for r in layout.lip_rows[:-1]] + [border]
    pts = np.array(rows)
    ext = np.vstack([2 * pts[0] - pts[1], pts, 2 * pts[-1] - pts[-2]])
    out = []
    for i in range(len(pts) - 1):
        p0, p1, p2, p3 = ext[i : i + 4]
        for t in np.linspace(0, 1, per_row, endpoint=False):
            out.append(
                0.5
                * (
                    2 * p1
                    + (-p0 + p2) * t
                    + (2 * p0 - 5 * p1 + 4 * p2 - p3) * t**2
                    + (-p0 + 3 * p1 - 3 * p2 + p3) * t**3
                )
            )
    out.append(pts[-1])
    return np.array(out)


def fit_net(layout: CurveLayout, curves: list[np.ndarray], params: list[np.ndarray]) -> np.ndarray:
    """Control net (n, m, 3): each curve fitted in v, then each row of those fitted round u."""
    n, m = layout.net
    per_curve = np.stack(
        [
            fit_open(v, c, m, layout.degree, smooth=layout.smooth_v)
            for c, v in zip(curves, params, strict=True)
        ]
    )  # (K, m, 3)
    k = len(curves)
    u = np.arange(k) / k
    net = np.empty((n, m, 3))
    for j in range(m):
        net[:, j] = fit_periodic(u, per_curve[:, j], n, layout.degree, smooth=layout.smooth_u)
    return net


def head_net(layout: CurveLayout, shape: Field, dense_curves: int = 100) -> np.ndarray:
    curves, params = build_curves(layout, shape, dense_curves)
    return fit_net(layout, curves, params)
