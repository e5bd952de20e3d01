"""The page's model lists a grid part's triangles as bits in grid order, and a strands part's
"blended" bits follow the order the page builds its triangles in (plugins/web/static/face.js
reads both), so the page blends the triangles GLScene blends; a trimmed part's "edge" bits
mark, in the same order, the triangles it draws with the discarding shader."""

from __future__ import annotations

import numpy as np

from mimika.pipeline.api import PartTopology, near_alpha
from mimika.plugins.nurbs.gpu import apart_bits, kept_triangles

NU, NV = 5, 4


def page_triangles(bits: np.ndarray, nu: int, nv: int) -> np.ndarray:
    """The triangles face.js builds from a part's "kept" bits (its loop, in Python)."""
    out = []
    for i in range(nu - 1):
        for j in range(nv - 1):
            a, cell = i * nv + j, (i * (nv - 1) + j) * 2
            if bits[cell >> 3] >> (cell & 7) & 1:
                out.append([a, a + nv, a + nv + 1])
            if bits[(cell + 1) >> 3] >> ((cell + 1) & 7) & 1:
                out.append([a, a + nv + 1, a + 1])
    return np.array(out, np.int64)


def grid_triangles(nu: int, nv: int) -> np.ndarray:
    return np.array(
        [t for i in range(nu - 1) for j in range(nv - 1) for t in (
            [i * nv + j, (i + 1) * nv + j, (i + 1) * nv + j + 1],
            [i * nv + j, (i + 1) * nv + j + 1, i * nv + j + 1],
        )]
    )  # fmt: skip


def test_kept_triangles_come_back_in_the_order_the_page_builds_them() -> None:
    rng = np.random.default_rng(1)
    full = grid_triangles(NU, NV)
    subset = full[rng.permutation(len(full))[:15]]  # some of them, shuffled
    bits, triangles = kept_triangles(subset, NU, NV)
    assert bits is not None
    assert np.array_equal(triangles, page_triangles(bits, NU, NV))
    assert {tuple(t) for t in triangles} == {tuple(t) for t in subset}


def test_triangles_off_the_grid_are_sent_as_they_are() -> None:
    odd = np.array([[0, 1, NV + 1], [0, NV, NV + 1]])  # the first is not one of the grid's
    bits, triangles = kept_triangles(odd, NU, NV)
    assert bits is None and np.array_equal(triangles, odd)


def test_blended_bits_mark_the_triangles_short_of_full_coverage_in_the_page_order() -> None:
    u, v = np.meshgrid(np.linspace(0, 1, NU), np.linspace(0, 1, NV), indexing="ij")
    uv = np.stack([u.ravel(), v.ravel()], 1).astype(np.float32)
    texture = np.full((16, 16, 4), 255, np.uint8)
    texture[:, 12:, 3] = 90  # u > 3/4 thins out
    part = PartTopology(name="hair", indices=grid_triangles(NU, NV), uv=uv, texture=texture, strands=True)
    _, triangles = kept_triangles(grid_triangles(NU, NV)[::-1], NU, NV)  # sent in another order
    bits = np.unpackbits(apart_bits(part, triangles, uv, strands=True), bitorder="little")[: len(triangles)]
    expected = near_alpha(texture[..., 3], uv, triangles, 255)
    assert np.array_equal(bits.astype(bool), expected)
    assert 0 < expected.sum() < len(expected)  # some blended, some opaque


def test_edge_bits_mark_a_trimmed_parts_triangles_near_a_cut_in_the_page_order() -> None:
    """The page draws those with the discarding shader and the rest with the plain one, as
    GLScene does: the plain one's pixels cost a software rasterizer half as much."""
    u, v = np.meshgrid(np.linspace(0, 1, NU), np.linspace(0, 1, NV), indexing="ij")
    uv = np.stack([u.ravel(), v.ravel()], 1).astype(np.float32)
    texture = np.full((16, 16, 4), 255, np.uint8)
    texture[:4, :4, 3] = 0  # an opening in one corner
    part = PartTopology(name="face", indices=grid_triangles(NU, NV), uv=uv, texture=texture)
    _, triangles = kept_triangles(grid_triangles(NU, NV)[::-1], NU, NV)
    bits = np.unpackbits(apart_bits(part, triangles, uv, strands=False), bitorder="little")[: len(triangles)]
    expected = near_alpha(texture[..., 3], uv, triangles, 128)
    assert np.array_equal(bits.astype(bool), expected)
    assert 0 < expected.sum() < len(expected)  # some near the cut, most not
