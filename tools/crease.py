"""The crease across the cheeks at nostril height (issue 26, item 7), measured.

    .venv/bin/python tools/crease.py

Where the face's knots bunch for the nostrils, the fitted surface bends sharply in a
horizontal line across each cheek (strongest in oh, ou, CH and fear). This poses the face
(uniform tessellation 240, every viseme and emotion), walks the grid's rows up the cheeks
(|x| 25-60 mm from the middle, 58-25 mm below the eyes' height, facing the camera) and prints,
per pose, the sharpest bend: the angle between neighbouring normals per millimetre of
surface (degrees/mm), with its height, beside the median bend of the same cheeks. A smooth
cheek bends by a few degrees per millimetre at most; a crease is a line of many times that.

Measured (tessellation 240): with the targets fitted under a smoothness counted in control
points, fear 53, SS 27, ou 26, E 25, oh 21, CH 14 deg/mm against 7.2 in the neutral face; with
the smoothness over the control points' spacing (plugins/nurbs/fitting.py, `metric`) and three
times its weight on the face (tools/fit_head.py target_smoothness), disgust 14.6, ou 12.7 and
every other pose 5.2-7.2, the neutral's 7.2 being the skin's own fit; with disgust's and ou's
targets smoother still (tools/fit_head.py SMOOTHER), disgust 10.6, ou 6.0, the rest 5.2-7.3.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT)]

from mimika.plugins.gl.contact import SETTLE_S, pose_track, standard_poses  # noqa: E402
from mimika.plugins.nurbs.animator import NurbsAnimator  # noqa: E402

EYES_Y = 0.012
CHEEK_X = (0.025, 0.060)
CHEEK_Y = (EYES_Y - 0.058, EYES_Y - 0.025)


def bends(grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per pair of neighbours along the grid's second axis: degrees per mm, and the pair's
    midpoint; `grid` (nu, nv, 6) points and unit normals."""
    p, n = grid[..., :3], grid[..., 3:6]
    step = np.linalg.norm(np.diff(p, axis=1), axis=-1) * 1000
    cosine = np.clip((n[:, 1:] * n[:, :-1]).sum(-1), -1, 1)
    degrees = np.degrees(np.arccos(cosine)) / np.maximum(step, 1e-6)
    return degrees, 0.5 * (p[:, 1:] + p[:, :-1])


def cheek(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    x, y = np.abs(points[..., 0]), points[..., 1]
    return (x > CHEEK_X[0]) & (x < CHEEK_X[1]) & (y > CHEEK_Y[0]) & (y < CHEEK_Y[1]) & (normals[..., 2] > 0.3)


def measure(tessellation: int = 240) -> list[tuple[str, float, float, float]]:
    """(pose, sharpest bend deg/mm, its height in mm below the eyes, median bend)."""
    a = NurbsAnimator(NurbsAnimator.Config(model="ict", detail="uniform", tessellation=tessellation))
    nu, nv = a._sizes["face"]
    rows = []
    for pose in standard_poses():
        if pose.yaw:
            continue
        a.bind(pose_track(pose.weights))
        grid = np.asarray(a.mesh_at(SETTLE_S).vertices[0]).reshape(nu, nv, 6)
        results = []
        for g in (grid, grid.transpose(1, 0, 2)):  # along both of the grid's directions
            degrees, middle = bends(g)
            normals = 0.5 * (g[:, 1:, 3:6] + g[:, :-1, 3:6])
            inside = cheek(middle, normals)
            results.append((degrees[inside], middle[inside]))
        degrees = np.concatenate([d for d, _ in results])
        middle = np.concatenate([m for _, m in results])
        k = int(np.argmax(degrees))
        rows.append(
            (pose.label, float(degrees[k]), float((EYES_Y - middle[k, 1]) * 1000), float(np.median(degrees)))
        )
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tessellation", type=int, default=240)
    args = parser.parse_args(argv)
    rows = measure(args.tessellation)
    for label, sharpest, below, median in rows:
        print(
            f"  {label:14s} sharpest {sharpest:5.2f} deg/mm, {below:4.1f} mm below the eyes (median {median:.2f})"
        )
    worst = max(rows, key=lambda r: r[1])
    print(
        f"crease: sharpest bend {worst[1]:.2f} deg/mm ({worst[0]}), {worst[1] / worst[3]:.0f}x the median bend"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
