"""tools/cover_trim.py: a surface trimmed where it stands out in front of another's kept surface."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from tools.cover_trim import MARGIN, covered, eroded, nearest  # noqa: E402

SIDE = 64
SPAN_M = 0.064  # texels 1 mm apart
UP = np.broadcast_to(np.array([0.0, 0.0, 1.0]), (SIDE, SIDE, 3))
BELOW = np.array([0.032, 0.032, -0.1])
"""The centre the sheets face away from."""


def sheet(x0: float, z: float) -> np.ndarray:
    """(SIDE, SIDE, 3) points of a flat sheet from x0 along x and y, at height z."""
    u = x0 + np.arange(SIDE) * SPAN_M / SIDE
    x, y = np.meshgrid(u, np.arange(SIDE) * SPAN_M / SIDE, indexing="ij")
    return np.stack([x, y, np.full_like(x, z)], -1)


def test_nearest_finds_the_nearest_within_reach_and_nothing_beyond() -> None:
    rng = np.random.default_rng(1)
    points, queries = rng.uniform(0, 0.05, (500, 3)), rng.uniform(0, 0.05, (200, 3))
    found = nearest(points, queries, 0.004)
    distance = np.linalg.norm(queries[:, None] - points[None], axis=-1)
    within = distance.min(axis=1) <= 0.004
    assert np.array_equal(found >= 0, within) and within.sum() > 50
    assert np.array_equal(found[within], np.argmin(distance, axis=1)[within])


def test_a_sheet_is_trimmed_in_front_of_the_cover_but_not_beyond_its_edge_nor_behind_it() -> None:
    cover = sheet(0.0, 0.0)  # kept over its first half in x: its edge at x = 32 mm
    cover_kept = np.zeros((SIDE, SIDE), bool)
    cover_kept[: SIDE // 2] = True
    kept = np.ones((SIDE, SIDE), bool)
    for z in (0.002, -0.0002):  # 2 mm in front of it, crossing it
        trimmed = sheet(0.016, z)  # from x = 16 mm: its first 16 columns' texels lie on the cover
        out = covered(kept, trimmed, cover_kept, cover, UP, BELOW)
        x = trimmed[..., 0]
        inside = x < 0.032 - (MARGIN + 0.5) * SPAN_M / SIDE
        y = trimmed[..., 1] / (SPAN_M / SIDE)  # in texels: the cover's border is an edge too
        assert np.all(out[inside & (y > MARGIN + 0.5) & (y < SIDE - MARGIN - 1.5)])
        assert not np.any(out[x >= 0.032 - MARGIN * SPAN_M / SIDE])  # the margin, and beyond the edge
    assert not covered(kept, sheet(0.016, -0.002), cover_kept, cover, UP, BELOW).any()  # hidden behind it
    assert not covered(
        kept, sheet(0.016, 0.01), cover_kept, cover, UP, BELOW
    ).any()  # 10 mm off: another surface
    facing = covered(kept, sheet(0.016, -0.002), cover_kept, cover, -UP, BELOW)  # in front of it, but
    assert not facing.any()  # the cover faces the centre (the back of an ear, the head behind it)


def test_eroded_counts_the_border_as_an_edge() -> None:
    mask = np.ones((10, 10), bool)
    inner = eroded(mask, 2)
    assert inner.sum() == 36 and inner[2:8, 2:8].all()
