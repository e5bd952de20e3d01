"""Hair for the fitted head (issue 26): one NURBS shell per style over the skull, its hairline
and strands in an RGBA texture whose alpha is the strands' coverage (the part is drawn as
strands: opaque where the coverage is full, blended where the hair thins at its hairline).

A shell is a bicubic surface closed round the head (u: azimuth, seen from above clockwise so
that its normal points out) from a pole on the crown (v = 0) down to the style's lowest
reach. It lies at the skin plus the style's thickness along rays from the skull's centre,
where the skull is star-shaped, so the fit has no folds; a long style hangs as a curtain of
the horizontal radius it had at the ears, two-sided (past the cheeks, a front view sees the
inside of the hair behind the head). The texture's RGB is a grey strand pattern: the
animator multiplies it by the hair colour (animator.hair_color), so one model serves every
colour. Styles are parts of kind "static" with params {"hair": style}; the animator keeps the
one animator.hair names (plugins/nurbs/hair.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from PIL import Image, ImageFilter

from mimika.plugins.nurbs.model import Part
from tools.authoring.authoring import smoothstep
from tools.authoring.shaping import closed_static_part, fit_closed

NET = (28, 16)
"""Control points round the head and from the crown down."""
TEXTURE = (512, 256)
"""Texels round the head (u) and down (v)."""
RISE_M = 0.03
"""Distance from the hairline (over the head, round it as well as up: from_hairline) over
which the hair grows from its edge to its full thickness."""
FRAY_M = 0.003
"""How unevenly the strands end at the hairline."""
FRINGE_M = 0.008
"""How far below the hairline the longest thinning strands reach (the shortest: 40% of it)."""
FULL_M = 0.0015
"""How far above the hairline the hair covers the skin fully."""
BINS_DEG = 3.0
CURTAIN_CLEARS_Y = -0.10
"""Long hair hangs clear of the skin above this height (the ears, the jaw)."""
"""Angular size of the bins in which the skin's outermost radius is found."""


@dataclass(frozen=True)
class Style:
    name: str
    reach_deg: float
    """Polar angle from the crown where the shell ends (its texture trims it earlier)."""
    crown_m: float
    """Thickness on top of the head."""
    edge_m: float
    """Thickness at the hairline."""
    hairline: tuple[tuple[float, float], ...]
    """(azimuth from the face in degrees, height y of the hairline in metres), 0 to 180."""
    curtain_from_deg: float = 180.0
    """Polar angle below which the hair hangs straight down (long styles)."""


STYLES = (
    Style(
        "short", 128.0, 0.016, 0.0015,
        ((0, 0.083), (20, 0.081), (40, 0.073), (55, 0.061), (66, 0.047), (74, 0.030), (79, 0.008),
         (84, 0.012), (90, 0.036), (104, 0.040), (122, 0.018), (150, -0.030), (180, -0.048)),
    ),
    Style(
        "long", 158.0, 0.018, 0.0035,
        ((0, 0.081), (20, 0.079), (40, 0.070), (50, 0.058), (56, 0.036), (60, -0.020), (66, -0.080),
         (90, -0.120), (180, -0.135)),
        curtain_from_deg=75.0,
    ),
)  # fmt: skip
DEFAULT_COLOUR = (0.23, 0.15, 0.10)
"""A mid-dark brown; the model's own (animator.hair_color overrides it)."""


def skin_radii(points: np.ndarray, centre: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(azimuth bin centres x polar bin centres) table of the skin's outermost distance from
    `centre`, holes filled from their neighbours; with the bins' (azimuth, polar) in radians."""
    d = points - centre
    r = np.linalg.norm(d, axis=1)
    azimuth = np.arctan2(d[:, 0], d[:, 2])
    polar = np.arccos(np.clip(d[:, 1] / r, -1, 1))
    na, npol = round(360 / BINS_DEG), round(180 / BINS_DEG)
    ia = np.clip(((azimuth + np.pi) / (2 * np.pi) * na).astype(int), 0, na - 1)
    ip = np.clip((polar / np.pi * npol).astype(int), 0, npol - 1)
    table = np.full((na, npol), np.nan)
    np.fmax.at(table, (ia, ip), r)
    for _ in range(npol):  # fill each hole from the bins round it
        missing = np.isnan(table)
        if not missing.any():
            break
        padded = np.pad(table, ((1, 1), (0, 0)), mode="wrap")
        padded = np.pad(padded, ((0, 0), (1, 1)), mode="edge")
        stack = np.stack([padded[1:-1, :-2], padded[1:-1, 2:], padded[:-2, 1:-1], padded[2:, 1:-1]])
        known = ~np.isnan(stack)
        mean = np.where(known, stack, 0.0).sum(0) / np.maximum(known.sum(0), 1)
        table = np.where(missing & known.any(0), mean, table)
    bins_a = -np.pi + (np.arange(na) + 0.5) * 2 * np.pi / na
    bins_p = (np.arange(npol) + 0.5) * np.pi / npol
    return table, np.stack(np.meshgrid(bins_a, bins_p, indexing="ij"), -1)


def _lookup(table: np.ndarray, azimuth: np.ndarray, polar: np.ndarray) -> np.ndarray:
    """Bilinear read of the radius table (azimuth wraps)."""
    na, npol = table.shape
    x = (azimuth + np.pi) / (2 * np.pi) * na - 0.5
    y = np.clip(polar / np.pi * npol - 0.5, 0, npol - 1)
    x0, y0 = np.floor(x).astype(int), np.minimum(np.floor(y).astype(int), npol - 2)
    fx, fy = x - x0, y - y0
    x0, x1 = x0 % na, (x0 + 1) % na
    return (
        table[x0, y0] * (1 - fx) * (1 - fy)
        + table[x1, y0] * fx * (1 - fy)
        + table[x0, y0 + 1] * (1 - fx) * fy
        + table[x1, y0 + 1] * fx * fy
    )


def _direction(azimuth: np.ndarray, polar: np.ndarray) -> np.ndarray:
    return np.stack([np.sin(polar) * np.sin(azimuth), np.cos(polar), np.sin(polar) * np.cos(azimuth)], -1)


def hairline(style: Style, azimuth: np.ndarray) -> np.ndarray:
    """The hairline's height at each azimuth (radians, 0 at the face, either side)."""
    degrees = np.degrees(np.abs(np.angle(np.exp(1j * azimuth))))
    return np.interp(degrees, *zip(*style.hairline, strict=True))


def from_hairline(style: Style, azimuth: np.ndarray, height: np.ndarray, across: np.ndarray) -> np.ndarray:
    """Distance over the head from each point (azimuth, height, horizontal radius) to the
    nearest point of the hairline, round the head as well as up: where the hairline runs
    steeply (the temples), the hair beside it is as thin as the hair above a level one; a
    thickness by height alone stood a thick slab off the temple, open to the background."""
    samples = np.radians(np.arange(-180.0, 180.0, 1.0))
    line = hairline(style, samples)
    nearest = np.full(np.shape(azimuth), np.inf)
    for a, h in zip(samples, line, strict=True):
        turn = np.angle(np.exp(1j * (azimuth - a)))  # wrapped to (-pi, pi]
        nearest = np.minimum(nearest, np.hypot(across * turn, height - h))
    return nearest


def shell_points(
    style: Style, table: np.ndarray, centre: np.ndarray, u: np.ndarray, v: np.ndarray
) -> np.ndarray:
    """The shell at parameters (u round, v down), before the spline fit: thin at the hairline,
    its full thickness a few centimetres above it."""
    azimuth = np.pi - 2 * np.pi * u  # clockwise from above, starting at the back
    polar = np.radians(style.reach_deg) * v
    direction = _direction(azimuth, polar)
    skin = _lookup(table, azimuth, polar)
    height = centre[1] + skin * direction[..., 1]
    across = skin * np.sin(polar)  # the horizontal radius there: arc length per radian of azimuth
    inside = np.where(height > hairline(style, azimuth), from_hairline(style, azimuth, height, across), 0.0)
    radius = skin + style.edge_m + (style.crown_m - style.edge_m) * smoothstep(0.0, RISE_M, inside)
    if style.curtain_from_deg < 180:  # below it, hang straight, clear of the ears and the jaw
        start = np.radians(style.curtain_from_deg)
        reach = _reach(table, centre, start) + style.crown_m * 0.6
        across = np.interp(
            azimuth,
            np.linspace(-np.pi, np.pi, len(reach), endpoint=False) + np.pi / len(reach),
            reach,
            period=2 * np.pi,
        )
        curtain = across / np.maximum(np.sin(polar), 1e-3)
        radius = np.where(polar > start, np.maximum(radius, np.minimum(curtain, 0.3)), radius)
    return centre + radius[..., None] * direction


def _reach(table: np.ndarray, centre: np.ndarray, start: float) -> np.ndarray:
    """Per azimuth bin, the skin's largest horizontal distance from the centre's vertical below
    polar angle `start`, down to the jaw (the neck's flare at the shoulders left out)."""
    npol = table.shape[1]
    polar = (np.arange(npol) + 0.5) * np.pi / npol
    height = centre[1] + table * np.cos(polar)[None, :]
    across = np.where(
        (polar[None, :] >= start) & (height > CURTAIN_CLEARS_Y), table * np.sin(polar)[None, :], 0.0
    )
    reach = across.max(axis=1)
    return np.maximum(reach, np.maximum(np.roll(reach, 1), np.roll(reach, -1)))


def shell_net(style: Style, table: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Control points (NET) fitted to the shell."""
    return fit_closed(lambda u, v: shell_points(style, table, centre, u, v), NET)


def strand_texture(style: Style, table: np.ndarray, centre: np.ndarray, seed: int = 7) -> np.ndarray:
    """RGBA (rows v from 1 down to 0, as paint_texture's): grey strands brighter at their
    middle; alpha the strands' coverage of the skin (the part is drawn as strands): full
    above the frayed hairline, thinning below it in wisps of uneven length to nothing, so the
    hair does not end in a cut edge."""
    width, height = TEXTURE
    rng = np.random.default_rng(seed)
    u = (np.arange(width) + 0.5) / width
    v = 1.0 - (np.arange(height) + 0.5) / height
    uu, vv = np.meshgrid(u, v)
    points = shell_points(style, table, centre, uu, vv)
    fray = np.convolve(rng.random(width + 4), np.ones(5) / 5, mode="valid")  # strand ends, uneven
    above = points[..., 1] - hairline(style, np.pi - 2 * np.pi * uu) + FRAY_M * fray[None, :]
    reach = FRINGE_M * (0.4 + 0.6 * np.convolve(rng.random(width + 1), np.ones(2) / 2, mode="valid"))
    thinning = np.clip((above + reach[None, :]) / (reach[None, :] + FULL_M), 0, 1) ** 1.5
    wisps = 0.55 + 0.45 * rng.random((height, width))  # strands, not a gradient
    alpha = np.where(above >= FULL_M, 1.0, thinning * wisps)
    streaks = np.repeat(rng.random((1, width * 2)), height, axis=0)
    streaks = np.asarray(
        Image.fromarray(np.uint8(255 * streaks)).resize((width, height)).filter(ImageFilter.GaussianBlur(0.6))
    )
    grain = rng.random((height // 8, width)) * 0.5 + 0.5
    grain = np.asarray(Image.fromarray(np.uint8(255 * grain)).resize((width, height), Image.BILINEAR)) / 255
    grey = 0.62 + 0.30 * (streaks / 255) * grain
    grey *= 0.78 + 0.22 * smoothstep(0.0, 0.012, above)  # darker where the strands end
    rgb = np.repeat(np.clip(grey, 0, 1)[..., None], 3, -1)
    return np.dstack([np.round(255 * rgb), np.round(255 * alpha)]).astype(np.uint8)


def hair_parts(skin_points: np.ndarray, centre: np.ndarray) -> list[Part]:
    """One static part per style, over the skin points (K, 3) of the neutral head."""
    table, _ = skin_radii(skin_points, centre)
    n, m = NET
    parts = []
    for style in STYLES:
        net = shell_net(style, table, centre)
        part = closed_static_part(
            f"hair_{style.name}",
            net,
            texture=strand_texture(style, table, centre),
            color=DEFAULT_COLOUR,
            specular=0.12,
            shininess=14.0,
            params={
                "hair": style.name,
                "strands": True,
                "two_sided": style.curtain_from_deg < 180,  # the curtain's inside shows past the cheeks
                "grid": [2 * n, 3 * m // 2],
            },
        )
        parts.append(part)
    return parts


def brow_mask(size: int, seed: int = 5) -> np.ndarray:
    """(size, size) uint8 coverage of the brows in the face chart (rows from v = 1 down, as
    its texture): an arch over each eye, thick at the nose and thin at the tail, made of short
    slanted strokes. The animator paints it in the hair colour (plugins/nurbs/looks.py)."""
    rng = np.random.default_rng(seed)
    v, u = np.mgrid[0:size, 0:size]
    u, v = (u + 0.5) / size, 1.0 - (v + 0.5) / size
    coverage = np.zeros((size, size))
    strokes = np.asarray(
        Image.fromarray(np.uint8(255 * rng.random((size // 6, size // 3)))).resize(
            (size, size), Image.BILINEAR
        )
    )
    for centre, outward in BROWS:
        s = (u - centre) * outward / BROW_HALF_LENGTH  # -1 at the nose end, 1 at the tail
        arch = BROW_V + 0.012 * (1 - ((s - 0.25) / 1.25) ** 2) - 0.008
        half = 0.019 - 0.010 * (s + 1) / 2
        # strokes slant outward and up: sample the stroke field along a sheared axis
        shear = np.clip((v - arch) / 0.02 + s * 0.5, -1, 1)
        grain = (
            strokes[
                np.clip(((shear + 1) / 2 * (size - 1)).astype(int), 0, size - 1), np.arange(size)[None, :]
            ]
            / 255
        )
        along = smoothstep(1.0, 0.75, np.abs(s)) * (s > -1.05)
        across = smoothstep(half, half * 0.35, np.abs(v - arch))
        coverage = np.maximum(coverage, along * across * (0.55 + 0.45 * grain))
    return np.round(255 * np.clip(coverage, 0, 1)).astype(np.uint8)


BROWS = ((0.31, -1.0), (0.69, 1.0))
"""(u of each brow's middle, the direction of its tail in u) in the face chart."""
BROW_V = 0.775
BROW_HALF_LENGTH = 0.078
