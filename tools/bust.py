"""Shoulders in a garment for the fitted head (issue 26), so that a portrait ends in a bust
rather than a cut neck.

One bicubic surface closed round a vertical axis through the neck: its top is a collar a
little wider than the widest neck of the identities (the skin, cut at NECK_CUT, ends inside
it), then the shoulders widen into a rounded-square section down to the chest. It is a part
of kind "static" with params {"body": true}: the animator keeps it still while the head
sways and turns on the neck inside the collar (plugins/nurbs/animator.py), and the web page
draws it without the head's matrix. It is two-sided: past the neck, the collar's far side
shows its inside, where a one-sided surface showed the background through.
"""

from __future__ import annotations

import numpy as np

from mimika.plugins.nurbs.model import Part
from tools.authoring.authoring import smoothstep
from tools.authoring.shaping import closed_static_part, fit_closed, smax

NET = (24, 12)
"""Control points round the body and down."""
COLLAR_TOP = (-0.150, -0.128)
"""The collar's top edge at the front and at the back (metres): a crew neck dips in front."""
CLEARANCE_M = 0.007
"""How far the collar stands off the widest neck."""
BOTTOM_Y = -0.42
SECTIONS = (
    # (height, half-width across the shoulders, half-depth front to back, squareness)
    (-0.130, 0.045, 0.045, 2.0),
    (-0.165, 0.100, 0.075, 2.0),
    (-0.180, 0.140, 0.095, 2.1),
    (-0.200, 0.170, 0.102, 2.3),
    (-0.225, 0.190, 0.108, 2.5),
    (-0.265, 0.200, 0.112, 2.7),
    (-0.420, 0.188, 0.112, 2.7),
)
"""The body's sections, a superellipse of each squareness; near the collar the skin (the
neck's flare into the shoulders) plus CLEARANCE_M is wider and wins."""
BLEND_M = 0.006
"""Radius of the smooth maximum between the sections and the skin."""
BIN_Y = 0.004
RIM_V = 0.05
"""The share of the rows (from the top) over which the collar's rim turns in to the neck."""
RIM_IN_M = 0.003
"""How far inside the neck's skin the rim ends."""
GARMENT = (0.17, 0.23, 0.31)
"""A slate-blue knit."""


def skin_table(neck_points: np.ndarray, centre_xz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(azimuth bins x height bins) of the skin's largest horizontal distance from the axis,
    0 where there is no skin; and the height bins' centres."""
    d = neck_points[:, [0, 2]] - centre_xz
    angle = np.arctan2(d[:, 0], d[:, 1])
    r = np.linalg.norm(d, axis=1)
    bins = 72
    heights = np.arange(BOTTOM_Y, COLLAR_TOP[1] + BIN_Y, BIN_Y)
    ia = ((angle + np.pi) / (2 * np.pi) * bins).astype(int) % bins
    iy = np.clip(np.round((neck_points[:, 1] - heights[0]) / BIN_Y).astype(int), 0, len(heights) - 1)
    table = np.zeros((bins, len(heights)))
    np.maximum.at(table, (ia, iy), r)
    table = np.maximum(table, np.maximum(np.roll(table, 1, 0), np.roll(table, -1, 0)))
    smooth = sum(np.roll(table, k, 0) for k in range(-2, 3)) / 5  # no notches in the collar
    return np.maximum(smooth, table * 0.97), heights


def _skin_at(table: np.ndarray, heights: np.ndarray, azimuth: np.ndarray, y: np.ndarray) -> np.ndarray:
    bins = table.shape[0]
    ia = ((azimuth + np.pi) / (2 * np.pi) * bins).astype(int) % bins
    iy = np.clip(np.round((y - heights[0]) / BIN_Y).astype(int), 0, len(heights) - 1)
    return table[ia, iy]


def _superellipse(azimuth: np.ndarray, width: float, depth: float, n: float) -> np.ndarray:
    """Distance from the centre to a superellipse |x/w|^n + |z/d|^n = 1 along each azimuth."""
    s, c = np.abs(np.sin(azimuth)) + 1e-9, np.abs(np.cos(azimuth)) + 1e-9
    return 1.0 / ((s / width) ** n + (c / depth) ** n) ** (1.0 / n)


def body_points(
    table: np.ndarray, heights: np.ndarray, centre_xz: np.ndarray, u: np.ndarray, v: np.ndarray
) -> np.ndarray:
    """The body at parameters (u round, clockwise from above from the back; v down)."""
    azimuth = np.pi - 2 * np.pi * u
    front = 0.5 + 0.5 * np.cos(azimuth)
    top = COLLAR_TOP[1] + (COLLAR_TOP[0] - COLLAR_TOP[1]) * front**2
    y = top + (BOTTOM_Y - top) * v**1.6  # rows closer where the shoulders curve
    levels = np.array([s[0] for s in SECTIONS])
    radii = np.stack([_superellipse(azimuth, w, d, n) for _, w, d, n in SECTIONS])
    below = np.clip(np.searchsorted(-levels, -y, side="right") - 1, 0, len(levels) - 2)
    t = smoothstep(0.0, 1.0, (y - levels[below]) / (levels[below + 1] - levels[below]))
    r0 = np.take_along_axis(radii, below[None], 0)[0]
    r1 = np.take_along_axis(radii, below[None] + 1, 0)[0]
    radius = smax(r0 + (r1 - r0) * t, _skin_at(table, heights, azimuth, y) + CLEARANCE_M, BLEND_M)
    # the collar's rim turns in under the skin, so no gap shows between the neck and the garment
    rim = smoothstep(0.0, RIM_V, v)
    radius = (_skin_at(table, heights, azimuth, top) - RIM_IN_M) * (1 - rim) + radius * rim
    x = centre_xz[0] + radius * np.sin(azimuth)
    z = centre_xz[1] + radius * np.cos(azimuth)
    return np.stack([x, y, z], -1)


def bust_part(neck_points: np.ndarray) -> Part:
    """The bust round the given neck points (skin between the collar's top and the cut, of
    the neutral face and of the identities it must clear)."""
    centre_xz = np.array([0.0, float(np.median(neck_points[:, 2]))])
    n, m = NET
    table, heights = skin_table(neck_points, centre_xz)
    net = fit_closed(lambda u, v: body_points(table, heights, centre_xz, u, v), NET, (4, 6))
    return closed_static_part(
        "bust",
        net,
        color=GARMENT,
        specular=0.05,
        shininess=8.0,
        params={"body": True, "two_sided": True, "grid": [2 * n, 2 * m]},
    )
