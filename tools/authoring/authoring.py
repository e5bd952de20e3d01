"""Helpers for authoring a head: where each control point sits, displacement fields, textures.

Targets are written as a few named movements ("jaw", "spread", "smile" ...) applied
to the neutral control net; `movements` turns amounts into displacements and
`sparse_target` keeps only the points a target really moves, within its regions.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from mimika.plugins.nurbs.basis import basis_matrices, clamped_uniform_knots, periodic_knots
from mimika.plugins.nurbs.model import Part, Target
from mimika.plugins.nurbs.primitives import rotation
from mimika.plugins.nurbs.surface import NurbsSurface


def smoothstep(edge0: float, edge1: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - edge0) / (edge1 - edge0), 0.0, 1.0)
    return t * t * (3 - 2 * t)


def control_parameters(n: int, m: int, degree: int) -> tuple[np.ndarray, np.ndarray]:
    """Where each control column (closed u) and row (clamped v) has most influence, in [0, 1]."""
    dense = np.linspace(0, 1, 2001)
    bu, _ = basis_matrices(
        periodic_knots(np.linspace(0, 1, n + 1), degree), degree, n + degree, dense, fold=degree
    )
    bv, _ = basis_matrices(clamped_uniform_knots(m, degree), degree, m, dense)
    return dense[bu.argmax(0)], dense[bv.argmax(0)]


class Movements:
    """Named displacement fields over the neutral head net (n, m, 3)."""

    def __init__(self, net: np.ndarray, psi: np.ndarray, v_peak: np.ndarray, info: dict) -> None:
        self.net = net
        self.n, self.m = net.shape[:2]
        self.info = info
        self.mouth = np.asarray(info["mouth"])
        self.x, self.y, self.z = net[..., 0], net[..., 1], net[..., 2]
        self.up = np.broadcast_to(np.sin(psi)[:, None], (self.n, self.m))  # +1 upper lip .. -1 lower lip
        self.side = np.broadcast_to(np.cos(psi)[:, None], (self.n, self.m))  # +-1 at the corners
        self.v = np.broadcast_to(v_peak[None, :], (self.n, self.m))
        lip_share = info["lip_share"]
        self.lip = smoothstep(lip_share + 0.06, lip_share - 0.01, self.v)  # 1 on the lip rows
        half = info["mouth_half_width"]
        corner_x = half * np.sign(self.x + 1e-9)
        d_corner = np.hypot(self.x - corner_x, self.y - self.mouth[1])
        self.corner = np.exp(-((d_corner / 0.016) ** 2)) * (self.z > 0.03)
        self.near_mouth = np.exp(-((np.hypot(self.x / 1.6, self.y - self.mouth[1]) / 0.03) ** 2)) * (
            self.z > 0.03
        )

    def zero(self) -> np.ndarray:
        return np.zeros_like(self.net)

    def jaw(self, degrees: float) -> np.ndarray:
        """Open the jaw about the hinge in front of the ears: lower lip, chin and jaw follow."""
        hinge = np.asarray(self.info["jaw_hinge"])
        lower_lip = self.lip * smoothstep(0.35, -0.35, self.up)
        below = smoothstep(self.mouth[1] + 0.004, self.mouth[1] - 0.012, self.y)
        front = smoothstep(0.0, 0.04, self.z)
        neck_fade = smoothstep(-0.135, -0.1, self.y)
        w = np.maximum(lower_lip, (1 - self.lip) * below * front * neck_fade)
        r = rotation((1, 0, 0), np.radians(degrees))
        moved = (self.net - hinge) @ r.T + hinge
        return w[..., None] * (moved - self.net)

    def press(self, amount: float) -> np.ndarray:
        """Close and press the lips together: the lip line seals."""
        d = self.zero()
        gap = self.info["lip_gap"]
        d[..., 1] = -np.sign(self.up) * self.lip * (gap * 0.5 + 0.001) * amount * np.abs(self.up) ** 0.5
        d[..., 2] = -0.0015 * amount * self.lip
        return d

    def lower_lip_tuck(self, amount: float) -> np.ndarray:
        """F/V: the lower lip rises and tucks back under the upper teeth."""
        lower = self.lip * smoothstep(0.2, -0.5, self.up)
        d = self.zero()
        d[..., 1] = (0.0035 + self.info["lip_gap"]) * lower * amount
        d[..., 2] = -0.004 * lower * amount
        return d

    def spread(self, amount: float) -> np.ndarray:
        w = np.maximum(self.lip, self.near_mouth)
        d = self.zero()
        d[..., 0] = 0.005 * amount * np.clip(self.x / self.info["mouth_half_width"], -1.2, 1.2) * w
        d[..., 2] = -0.0015 * amount * np.abs(self.side) * w
        return d

    def round(self, amount: float) -> np.ndarray:
        """Rounded lips (ou, oh): narrower, taller opening."""
        w = np.maximum(self.lip, 0.5 * self.near_mouth)
        d = self.zero()
        d[..., 0] = -0.4 * amount * self.x * w
        d[..., 1] = (
            amount
            * self.lip
            * (0.25 * (self.y - self.mouth[1]) + 0.0022 * np.sign(self.up) * np.abs(self.up))
        )
        return d

    def protrude(self, amount: float) -> np.ndarray:
        d = self.zero()
        d[..., 2] = 0.006 * amount * np.maximum(self.lip, 0.4 * self.near_mouth)
        return d

    def smile(self, amount: float) -> np.ndarray:
        w = np.maximum(self.corner, 0.6 * self.lip * np.abs(self.side) ** 3)
        d = self.zero()
        d[..., 0] = 0.004 * amount * np.sign(self.x) * w
        d[..., 1] = 0.005 * amount * w
        d[..., 2] = -0.002 * amount * w
        return d

    def frown(self, amount: float) -> np.ndarray:
        w = np.maximum(self.corner, 0.6 * self.lip * np.abs(self.side) ** 3)
        d = self.zero()
        d[..., 1] = -0.004 * amount * w
        return d

    def stretch(self, amount: float) -> np.ndarray:
        w = np.maximum(self.corner, 0.6 * self.lip * np.abs(self.side) ** 2)
        d = self.zero()
        d[..., 0] = 0.004 * amount * np.sign(self.x) * w
        d[..., 1] = -0.0015 * amount * w
        return d

    def _blob(self, centre_x: float, centre_y: float, radius: float, min_z: float = 0.03) -> np.ndarray:
        dx = np.abs(self.x) - centre_x
        return np.exp(-((np.hypot(dx, self.y - centre_y) / radius) ** 2)) * (self.z > min_z) * (1 - self.lip)

    def cheek_raise(self, amount: float) -> np.ndarray:
        w = self._blob(0.036, -0.018, 0.02)
        d = self.zero()
        d[..., 1] = 0.003 * amount * w
        d[..., 2] = 0.0015 * amount * w
        return d

    def upper_lip_raise(self, amount: float) -> np.ndarray:
        w = self.lip * smoothstep(-0.2, 0.5, self.up) + 0.5 * self._blob(0.0, self.mouth[1] + 0.014, 0.012)
        d = self.zero()
        d[..., 1] = 0.003 * amount * w
        return d

    def sneer(self, amount: float) -> np.ndarray:
        """Disgust, on the head's left side: the upper lip and the cheek beside the nose pull up."""
        left = smoothstep(-0.004, 0.012, self.x)
        lip = self.lip * smoothstep(-0.2, 0.5, self.up)
        w = left * np.maximum(lip, self._blob(0.016, self.mouth[1] + 0.022, 0.016))
        d = self.zero()
        d[..., 1] = 0.0035 * amount * w
        d[..., 2] = 0.001 * amount * w
        return d

    def nose_wrinkle(self, amount: float) -> np.ndarray:
        w = self._blob(0.013, -0.012, 0.012, min_z=0.06)
        d = self.zero()
        d[..., 1] = 0.002 * amount * w
        return d

    def _brow(self, inner: bool) -> np.ndarray:
        eye_x, eye_y = self.info["eye_x"], self.info["eye_y"]
        centre = 0.014 if inner else eye_x
        return self._blob(centre, eye_y + 0.02, 0.016 if inner else 0.024, min_z=0.04)

    def brow_up(self, amount: float) -> np.ndarray:
        d = self.zero()
        d[..., 1] = 0.006 * amount * self._brow(False)
        return d

    def brow_inner_up(self, amount: float) -> np.ndarray:
        d = self.zero()
        d[..., 1] = 0.005 * amount * self._brow(True)
        return d

    def brow_down(self, amount: float) -> np.ndarray:
        d = self.zero()
        d[..., 1] = -0.004 * amount * self._brow(False)
        d[..., 2] = 0.001 * amount * self._brow(False)
        return d

    def brow_together(self, amount: float) -> np.ndarray:
        d = self.zero()
        d[..., 0] = -0.003 * amount * np.sign(self.x) * self._brow(True)
        return d

    def build(self, recipe: dict[str, float]) -> np.ndarray:
        total = self.zero()
        for name, amount in recipe.items():
            total += getattr(self, name)(amount)
        return total


def sparse_target(
    name: str,
    kind: str,
    field: np.ndarray,
    regions: dict[str, np.ndarray],
    allowed: tuple[str, ...],
    threshold: float = 4e-4,
    lids: dict[str, float] | None = None,
    dominates: tuple[str, ...] = (),
    jaw: float = 0.0,
) -> Target:
    """Keep the control points moved by more than `threshold` (metres) inside the allowed regions."""
    flat = field.reshape(-1, 3)
    mask = np.zeros(len(flat), bool)
    for region in allowed:
        mask[regions[region]] = True
    moved = np.flatnonzero(mask & (np.linalg.norm(flat, axis=1) > threshold))
    return Target(name, kind, moved, flat[moved].copy(), allowed, dict(lids or {}), dominates, jaw)


def paint_texture(
    part: Part,
    size: int | tuple[int, int],
    colour: Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray],
) -> np.ndarray:
    """An (height, width, 3) uint8 image in (u, v) space: colour(points, normals, u, v) -> (..., 3) in 0..1.

    `size` is one side or (width, height); row 0 is v = 1 (image convention; renderers
    flip rows on upload). The head needs more texels across u than along v: its
    curves round the mouth are spaced unevenly, and the few over the crown cover
    the whole skull.
    """
    width, height = (size, size) if isinstance(size, int) else size
    surface: NurbsSurface = part.surface()
    tess = surface.tessellate(width, height)
    u, v = np.meshgrid(np.linspace(0, 1, width), np.linspace(0, 1, height), indexing="ij")
    rgb = colour(tess.points, tess.normals, u, v)  # (nu, nv, 3) indexed [u, v]
    image = np.transpose(rgb, (1, 0, 2))[::-1]  # rows v from 1 down to 0, columns u
    return np.clip(np.round(image * 255), 0, 255).astype(np.uint8)
