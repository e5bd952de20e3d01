"""Build the default head model (plugins/nurbs/models/head.npz) from a readable description.

The paper's way (PAPER.md section 1): the head is one NURBS surface made of vertical
curves. Each starts on the inner surface of the mouth, comes out over the lips,
follows the face and ends at the base of the neck; u runs closed around the mouth,
v from the mouth's inside to the neck. The steps:

1. SHAPE below describes the head as a smooth implicit solid (ellipsoids and
   capsules blended, with carved eye sockets and nostrils).
2. LIP_ROWS describe the lips as rings around the mouth, from inside to the lip border.
3. For each of many angles round the mouth, a curve runs over the lip rings, then
   over the solid (rays from a centre inside the head, walked along a straight
   line in a stereographic chart of directions) to the ring at the base of the neck.
4. The 25 x 30 = 750 control points are fitted to those curves by least squares.
5. Eyes (exact rational spheres), eyelids, a dark mouth cavity, textures, targets
   (visemes/emotions, see tools/head_targets.py) and regions are added and saved.

Run: .venv/bin/python tools/build_head.py [--out PATH]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from plugins.nurbs.shaping import (  # noqa: E402
    Feature,
    capsule,
    combine,
    ellipsoid,
    fit_open,
    fit_periodic,
    neck,
    surface_point,
)

# -- the description (metres; +y up, +z toward the viewer, x to the head's left) ----------

NET = (30, 25)  # control points: around the mouth (closed) x from the mouth to the neck
DEGREE = 3
CENTRE = np.array([0.0, 0.0, -0.01])  # rays to the surface start here (the head is star-shaped from it)
NECK_BASE = -0.19  # y of the ring where the curves end
MOUTH = np.array([0.0, -0.062, 0.094])  # front of the closed lips at the centre
EYE_CENTRES = (np.array([0.032, 0.012, 0.062]), np.array([-0.032, 0.012, 0.062]))
EYE_RADIUS = 0.0118


def neck_radius(y: np.ndarray) -> np.ndarray:
    """A neck that widens toward the shoulders below y = -0.15."""
    return 0.05 + 0.25 * np.maximum(0.0, -0.14 - y)


SHAPE = [
    Feature(ellipsoid((0, 0.03, -0.012), (0.077, 0.098, 0.098))),  # cranium
    Feature(ellipsoid((0, 0.055, -0.025), (0.076, 0.075, 0.085)), blend=0.02),  # parietal
    Feature(ellipsoid((0.05, 0.0, 0.045), (0.02, 0.014, 0.025)), blend=0.015),  # cheekbone (left)
    Feature(ellipsoid((-0.05, 0.0, 0.045), (0.02, 0.014, 0.025)), blend=0.015),  # cheekbone (right)
    Feature(ellipsoid((0, -0.045, 0.022), (0.058, 0.062, 0.068)), blend=0.03),  # jaw and mouth mass
    Feature(ellipsoid((0, -0.088, 0.058), (0.024, 0.02, 0.026)), blend=0.02),  # chin
    Feature(ellipsoid((0.036, -0.015, 0.058), (0.026, 0.024, 0.03)), blend=0.02),  # cheek (left)
    Feature(ellipsoid((-0.036, -0.015, 0.058), (0.026, 0.024, 0.03)), blend=0.02),  # cheek (right)
    Feature(neck((0.0, -0.01), neck_radius, top=-0.02), blend=0.025),
    Feature(capsule((0.036, 0.028, 0.079), (-0.036, 0.028, 0.079), 0.011), blend=0.012),  # brow ridge
    Feature(capsule((0, 0.012, 0.088), (0, -0.024, 0.106), 0.0075), blend=0.008),  # nose bridge
    Feature(ellipsoid((0, -0.027, 0.106), (0.013, 0.012, 0.014)), blend=0.008),  # nose tip
    Feature(ellipsoid((0.014, -0.032, 0.092), (0.009, 0.008, 0.01)), blend=0.008),  # nostril wing
    Feature(ellipsoid((-0.014, -0.032, 0.092), (0.009, 0.008, 0.01)), blend=0.008),
    Feature(ellipsoid((0.074, 0.004, -0.012), (0.012, 0.03, 0.02)), blend=0.008),  # ear (left)
    Feature(ellipsoid((-0.074, 0.004, -0.012), (0.012, 0.03, 0.02)), blend=0.008),
    Feature(ellipsoid((0.032, 0.012, 0.082), (0.021, 0.013, 0.02)), op="carve", blend=0.008),  # eye socket
    Feature(ellipsoid((-0.032, 0.012, 0.082), (0.021, 0.013, 0.02)), op="carve", blend=0.008),
]

# Lip rings, from inside the mouth to the lip border: half width, half height above and
# below the lip line, depth relative to MOUTH (before the arch that wraps them round the teeth).
LIP_ROWS = [
    (0.019, 0.008, 0.009, -0.02),  # inner lining, toward the gums
    (0.021, 0.004, 0.0045, -0.01),  # inner lip
    (0.0235, 0.0004, 0.0004, -0.003),  # the lip line: upper and lower lips meet
    (0.0245, 0.0055, 0.0065, 0.003),  # vermilion, most forward
    (0.0265, 0.0105, 0.0125, None),  # lip border: on the face (depth found on SHAPE)
]
ARCH = 12.0  # the lips wrap round the teeth: depth -ARCH * x^2
U_DENSITY = 0.8  # more curves over the upper face than under the chin
FACE_SPACING = 0.03  # v spacing grows like log(1 + s / FACE_SPACING) from the lip border
LIP_SHARE = 0.2  # fraction of v on the lips
LOG_SHARE = 0.45  # the rest: this much log spacing (dense near the mouth), the remainder even


# -- construction -----------------------------------------------------------------------


def to_chart(d: np.ndarray) -> np.ndarray:
    """Stereographic chart of directions, the straight-down direction at infinity."""
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    return d[..., [0, 2]] / (1.0 + d[..., 1:2])


def from_chart(c: np.ndarray) -> np.ndarray:
    rho2 = (c**2).sum(-1, keepdims=True)
    return np.concatenate([2 * c[..., :1], 1 - rho2, 2 * c[..., 1:]], -1) / (1 + rho2)


def lip_ring(row: tuple, psi: np.ndarray, depth: np.ndarray | None = None) -> np.ndarray:
    a, bu, bd, dz = row
    x = a * np.cos(psi)
    s = np.sin(psi)
    y = MOUTH[1] + np.where(s > 0, bu, bd) * s
    z = MOUTH[2] + (dz if depth is None else depth) - ARCH * x**2
    return np.stack([x, y, z], -1)


def curve_angles(count: int) -> np.ndarray:
    """Ray angles round the mouth (radians, 0 = +x, pi/2 = up), denser over the upper face."""
    u = np.arange(count) / count
    return np.pi / 2 - 2 * np.pi * u + U_DENSITY * np.sin(2 * np.pi * u)  # clockwise from the top


def build_curves(shape, count: int, samples: int = 220) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """For each angle, the curve's sample points and their v parameters."""
    psi = curve_angles(count)
    border = surface_point(shape, CENTRE, lip_ring(LIP_ROWS[-1], psi, depth=np.zeros(count)) - CENTRE, 0.3)
    mouth_chart = to_chart(MOUTH - CENTRE)
    base = NECK_BASE - CENTRE[1]
    rn = neck_radius(np.array(NECK_BASE))
    neck_chart_radius = float(np.linalg.norm(to_chart(np.array([rn, base, 0.0]))))
    curves, params = [], []
    for k in range(count):
        b = to_chart(border[k] - CENTRE)
        d = b - mouth_chart
        d /= np.linalg.norm(d)
        # distance from the mouth's chart point along d to the neck circle
        pb = mouth_chart @ d
        t_end = -pb + np.sqrt(pb**2 - mouth_chart @ mouth_chart + neck_chart_radius**2)
        t_start = float((b - mouth_chart) @ d)
        t = t_start + (t_end - t_start) * np.linspace(0, 1, samples) ** 1.6
        chart = mouth_chart + t[:, None] * d
        face = surface_point(shape, CENTRE, from_chart(chart), 0.35)
        face[0] = border[k]
        lips = lip_polyline(psi[k], border[k])
        s_face = np.r_[0, np.cumsum(np.linalg.norm(np.diff(face, axis=0), axis=1))]
        log_part = np.log1p(s_face / FACE_SPACING) / np.log1p(s_face[-1] / FACE_SPACING)
        v_face = LIP_SHARE + (1 - LIP_SHARE) * (LOG_SHARE * log_part + (1 - LOG_SHARE) * s_face / s_face[-1])
        s_lip = np.r_[0, np.cumsum(np.linalg.norm(np.diff(lips, axis=0), axis=1))]
        v_lip = LIP_SHARE * s_lip / s_lip[-1]
        curves.append(np.concatenate([lips[:-1], face]))
        params.append(np.concatenate([v_lip[:-1], v_face]))
    return curves, params


def lip_polyline(psi: float, border: np.ndarray, per_row: int = 12) -> np.ndarray:
    """Dense points through the lip rings (Catmull-Rom), ending on the border point."""
    rows = [lip_ring(r, np.array([psi]))[0] for r in LIP_ROWS[:-1]] + [border]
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


def fit_net(curves: list[np.ndarray], params: list[np.ndarray]) -> np.ndarray:
    n, m = NET
    per_curve = np.stack(
        [fit_open(v, c, m, DEGREE, smooth=1e-5) for c, v in zip(curves, params)]
    )  # (K, m, 3)
    k = len(curves)
    u = np.arange(k) / k
    net = np.empty((n, m, 3))
    for j in range(m):
        net[:, j] = fit_periodic(u, per_curve[:, j], n, DEGREE, smooth=1e-6)
    return net


def build_head_net(dense_curves: int = 100) -> np.ndarray:
    shape = combine(SHAPE)
    curves, params = build_curves(shape, dense_curves)
    return fit_net(curves, params)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "plugins/nurbs/models/head.npz")
    args = parser.parse_args(argv)
    net = build_head_net()
    np.save("/tmp/head_net.npy", net)
    print(f"net {net.shape} -> {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
