"""The NURBS engine: three evaluation methods agree, closed seams, exact spheres, clear errors."""

from __future__ import annotations

import numpy as np
import pytest

from mimika.plugins.nurbs.basis import cox_de_boor, find_spans, horner, polynomial_tables
from mimika.plugins.nurbs.primitives import sphere
from mimika.plugins.nurbs.surface import NurbsSurface, grid_indices


def random_surface(
    rng: np.random.Generator, p: int, q: int, closed: bool, n: int = 8, m: int = 7
) -> NurbsSurface:
    points = rng.normal(size=(n, m, 3))
    weights = rng.uniform(0.3, 3.0, (n, m))
    if closed:
        knots_u = np.r_[0.0, np.sort(rng.uniform(0, 1, n - 1)), 1.0]
    else:
        inner = np.sort(rng.uniform(0, 1, n - p - 1))
        if p >= 2 and len(inner) >= 2:
            inner[0] = inner[1]  # a repeated interior knot
        knots_u = np.r_[np.zeros(p + 1), inner, np.ones(p + 1)]
    knots_v = np.r_[np.zeros(q + 1), np.sort(rng.uniform(0, 1, m - q - 1)), np.ones(q + 1)]
    return NurbsSurface(points, weights, knots_u * 2 - 0.5, knots_v * 3, p, q, closed_u=closed)


DEGREES = [(1, 1), (2, 3), (3, 3), (4, 2), (5, 5), (1, 5)]


@pytest.mark.parametrize("closed", [False, True])
@pytest.mark.parametrize(("p", "q"), DEGREES)
def test_three_methods_agree_on_random_rational_surfaces(p: int, q: int, closed: bool) -> None:
    rng = np.random.default_rng(100 * p + 10 * q + closed)
    s = random_surface(rng, p, q, closed)
    u = rng.uniform(*s.domain_u, 30)
    v = rng.uniform(*s.domain_v, 30)
    u[:2], v[:2] = s.domain_u, s.domain_v  # the ends of the domain too
    ref_p, ref_n = s.evaluate(u, v, method="reference")
    for method in ("polynomial", "fast"):
        pts, nrm = s.evaluate(u, v, method=method)
        np.testing.assert_allclose(pts, ref_p, rtol=0, atol=1e-9)
        np.testing.assert_allclose(nrm, ref_n, rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(ref_n, axis=1), 1.0, atol=1e-12)


@pytest.mark.parametrize("closed", [False, True])
def test_tessellations_agree_and_float32_tessellator_is_close(closed: bool) -> None:
    s = random_surface(np.random.default_rng(7), 3, 3, closed)
    ref = s.tessellate(9, 7, method="reference")
    poly = s.tessellate(9, 7, method="polynomial")
    fast = s.tessellate(9, 7)
    for t in (poly, fast):
        np.testing.assert_allclose(t.points, ref.points, atol=1e-9)
        np.testing.assert_allclose(t.normals, ref.normals, atol=1e-9)
    assert fast.points.shape == (9, 7, 3) and fast.indices.dtype == np.uint32 and fast.uv.dtype == np.float32
    vertices = s.tessellator(9, 7).evaluate()
    assert vertices.dtype == np.float32 and vertices.shape == (63, 6)
    scale = np.abs(ref.points).max()
    np.testing.assert_allclose(vertices[:, :3], ref.points.reshape(-1, 3), atol=1e-5 * scale)
    np.testing.assert_allclose(vertices[:, 3:], ref.normals.reshape(-1, 3), atol=1e-3)


def test_tessellator_follows_a_moved_net() -> None:
    s = random_surface(np.random.default_rng(3), 3, 2, True)
    tess = s.tessellator(12, 10, dtype=np.float64)
    moved = s.control_points + np.random.default_rng(4).normal(scale=0.1, size=s.control_points.shape)
    weights = s.weights * 1.5
    got = tess.evaluate(moved, weights)
    want = NurbsSurface(moved, weights, s.knots_u, s.knots_v, 3, 2, closed_u=True).tessellate(
        12, 10, "reference"
    )
    np.testing.assert_allclose(got[:, :3], want.points.reshape(-1, 3), atol=1e-9)
    np.testing.assert_allclose(got[:, 3:], want.normals.reshape(-1, 3), atol=1e-9)


def test_closed_direction_is_periodic_and_the_seam_is_exact() -> None:
    s = random_surface(np.random.default_rng(11), 3, 3, True)
    a, b = s.domain_u
    v = np.linspace(*s.domain_v, 9)
    eps = 1e-7
    before, nb = s.evaluate(np.full(9, b - eps), v)
    after, na = s.evaluate(np.full(9, a + eps), v)
    np.testing.assert_allclose(before, after, atol=1e-5)  # C0 and smooth across the seam
    np.testing.assert_allclose(nb, na, atol=1e-4)
    grid = s.tessellator(16, 9).evaluate().reshape(16, 9, 6)
    assert np.array_equal(grid[0], grid[-1])  # bitwise: no crack at the seam


def test_a_rational_sphere_is_exact_with_outward_normals() -> None:
    centre = np.array([0.1, -0.2, 0.3])
    s = sphere(centre, 0.5)
    rng = np.random.default_rng(5)
    u, v = rng.uniform(0, 1, 200), rng.uniform(0.01, 0.99, 200)
    for method in ("reference", "polynomial", "fast"):
        pts, nrm = s.evaluate(u, v, method=method)
        np.testing.assert_allclose(np.linalg.norm(pts - centre, axis=1), 0.5, atol=1e-12)
        np.testing.assert_allclose(nrm, (pts - centre) / 0.5, atol=1e-9)
    vertices = s.tessellator(24, 13).evaluate()
    np.testing.assert_allclose(np.linalg.norm(vertices[:, 3:], axis=1), 1.0, atol=1e-5)  # poles too


def test_polynomial_pieces_match_the_recursion() -> None:
    knots = np.array([0, 0, 0, 0, 0.2, 0.5, 0.5, 0.9, 1, 1, 1, 1.0])
    p, count = 3, 8
    tables = polynomial_tables(knots, p, count)
    u = np.linspace(0, 1, 41)
    spans = find_spans(knots, p, count, u)
    values = horner(tables[0][spans], (u - knots[spans])[:, None])
    for k, (x, span) in enumerate(zip(u, spans, strict=False)):
        for r in range(p + 1):
            assert values[k, r] == pytest.approx(cox_de_boor(knots, span - p + r, p, x, 1.0), abs=1e-12)
    np.testing.assert_allclose(values.sum(axis=1), 1.0, atol=1e-12)  # partition of unity


def test_grid_triangles_wind_counter_clockwise_around_the_normal() -> None:
    s = NurbsSurface(
        np.dstack([*np.meshgrid(np.arange(4.0), np.arange(5.0), indexing="ij"), np.zeros((4, 5))]),
        degree_u=2,
        degree_v=2,
    )
    tess = s.tessellate(4, 4)
    pts = tess.points.reshape(-1, 3)
    tri = pts[grid_indices(4, 4)]
    face_normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    assert np.all(face_normals @ tess.normals.reshape(-1, 3)[0] > 0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"knots_u": np.linspace(0, 1, 5)}, "knots_u must have 8 values"),
        ({"knots_u": np.array([0, 0, 0, 0, 1, 0.5, 1, 1.0])}, "non-decreasing"),
        ({"weights": -np.ones((4, 5))}, "weights must all be > 0"),
        ({"weights": np.ones((4, 4))}, "weights must have shape"),
        ({"degree_u": 6}, "degree_u must be 1..5"),
        ({"degree_v": 5}, "cannot carry degree 5"),
        ({"closed_u": True, "knots_u": np.linspace(0, 1, 4)}, "breakpoints of one period"),
        ({"closed_u": True, "knots_u": np.array([0, 0.5, 0.4, 0.8, 1.0])}, "strictly increasing"),
        ({"knots_v": np.array([0, 0, 0, 0, 0, 0, 0, 0, 0.0])}, "empty domain"),
        ({"degree_v": 1, "knots_v": np.array([0, 0, 0.5, 0.5, 0.6, 1, 1.0])}, "repeats more than degree"),
    ],
)
def test_inconsistent_input_is_a_clear_value_error(kwargs: dict, message: str) -> None:
    points = np.zeros((4, 5, 3))
    args = {"degree_u": 3, "degree_v": 3, **kwargs}
    with pytest.raises(ValueError, match=message):
        NurbsSurface(points, **args)


def test_control_points_must_be_a_grid_of_3d_points() -> None:
    with pytest.raises(ValueError, match=r"shape \(n, m, 3\)"):
        NurbsSurface(np.zeros((4, 5, 2)))
    s = NurbsSurface(np.random.default_rng(0).normal(size=(4, 4, 3)), degree_u=2, degree_v=2)
    with pytest.raises(ValueError, match="outside the domain"):
        s.evaluate(np.array([1.5]), np.array([0.5]))
    with pytest.raises(ValueError, match="unknown method"):
        s.evaluate(np.array([0.5]), np.array([0.5]), method="magic")
