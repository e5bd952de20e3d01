"""The adaptive triangulation (plugins/nurbs/detail.py) and the animator drawing with it."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest

from mimika.pipeline.api import BuildContext, CameraConfig, ViewConfig, pixel_size
from mimika.pipeline.plugins import load_registry
from mimika.plugins.gl.contact import SETTLE_S, pose_track
from mimika.plugins.nurbs.animator import NurbsAnimator
from mimika.plugins.nurbs.detail import detail_tree, grid_side
from mimika.plugins.nurbs.surface import grid_indices

ROOT = Path(__file__).resolve().parents[1]


def bumpy_grid(side: int, seed: int) -> np.ndarray:
    """(1, side * side, 6): a height field of a few bumps, with unit normals."""
    rng = np.random.default_rng(seed)
    i, j = np.meshgrid(np.arange(side), np.arange(side), indexing="ij")
    z = np.zeros((side, side))
    for _ in range(5):
        ci, cj = rng.uniform(0, side - 1, 2)
        z += 0.05 * np.exp(-((i - ci) ** 2 + (j - cj) ** 2) / rng.uniform(1, 20))
    dz_i, dz_j = np.gradient(z, 1 / (side - 1))
    normals = np.stack([-dz_i, -dz_j, np.ones_like(z)], -1)
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
    points = np.stack([i / (side - 1), j / (side - 1), z], -1)
    return np.concatenate([points, normals], -1).reshape(1, -1, 6)


def twice_areas(triangles: np.ndarray, side: int) -> np.ndarray:
    """Signed, in (row, column): positive is counter-clockwise as grid_indices' triangles."""
    t = triangles.astype(np.int64)
    r, c = t // side, t % side
    return (r[:, 1] - r[:, 0]) * (c[:, 2] - c[:, 0]) - (c[:, 1] - c[:, 0]) * (r[:, 2] - r[:, 0])


def t_junctions(triangles: np.ndarray, side: int) -> int:
    """Vertices of the mesh that lie inside another triangle's edge: cracks when posed."""
    used = set(np.unique(triangles).tolist())
    found = 0
    for tri in triangles.astype(int).tolist():
        for p, q in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])):
            r0, c0, r1, c1 = p // side, p % side, q // side, q % side
            steps = max(abs(r1 - r0), abs(c1 - c0))
            for s in range(1, steps):
                found += (r0 + (r1 - r0) * s // steps) * side + c0 + (c1 - c0) * s // steps in used
    return found


def test_grid_sides_are_one_more_than_a_power_of_two() -> None:
    assert [grid_side(n) for n in (2, 3, 4, 17, 90, 129, 130)] == [3, 3, 5, 17, 129, 129, 257]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_triangulation_covers_the_grid_without_cracks(seed: int) -> None:
    side = 33
    forced = np.zeros(side * side, bool)
    forced[np.random.default_rng(seed).integers(0, side * side, 3)] = True
    tree = detail_tree(bumpy_grid(side, seed), forced)
    triangles = tree.triangles(1e-3, np.radians(20))
    full = len(grid_indices(side, side))
    assert len(triangles) < full // 2  # flat parts merged
    areas = twice_areas(triangles, side)
    assert areas.min() > 0 and areas.sum() == full  # all counter-clockwise, no overlap, no hole
    assert t_junctions(triangles, side) == 0
    around = np.isin(triangles, np.flatnonzero(forced)).any(axis=1)
    assert around.sum() >= 3 and np.all(areas[around] == 1)  # half-cells around a forced vertex


def test_a_flat_grid_is_two_triangles_and_no_tolerance_is_the_whole_grid() -> None:
    side = 9
    flat = bumpy_grid(side, 0)
    flat[..., 2], flat[..., 3:5], flat[..., 5] = 0.0, 0.0, 1.0
    tree = detail_tree(flat, np.zeros(side * side, bool))
    assert len(tree.triangles(1e-9, 1e-9)) == 2
    assert len(tree.triangles(-1.0, -1.0)) == len(grid_indices(side, side))


def fitted(**config: object) -> NurbsAnimator:
    return NurbsAnimator(NurbsAnimator.Config(model="ict", **config), BuildContext(registry=load_registry()))


def test_the_adaptive_face_draws_rows_of_the_welded_grid_and_fewer_triangles() -> None:
    """Every vertex drawn is a vertex of the next finer uniform grid, welded, so the adaptive
    face is the paper's surface at its vertices; only the triangles between them change."""
    adaptive = fitted(tessellation=64)
    uniform = fitted(tessellation=64, detail="uniform")
    for animator in (adaptive, uniform):
        animator.bind(pose_track({"aa": 1.0, "joy": 0.6}))
    mesh = adaptive.mesh_at(SETTLE_S)
    drawn = 0
    for slot, part in enumerate(adaptive.topology()):
        rows = adaptive.drawn_rows(part.name)
        vertices = mesh.vertices[slot]
        assert vertices.shape == (part.vertex_count, 6) and part.indices.max() < part.vertex_count
        if rows is None:
            continue
        drawn += 1
        grid = adaptive._grids[part.name]  # this frame's whole grid, welded
        np.testing.assert_array_equal(vertices, grid[rows])
        assert len(rows) < len(grid)
        assert len(grid) == grid_side(len(uniform._grid(part.name)) ** 0.5) ** 2  # 90 -> 129 a side
    assert drawn == 3  # face, scalp, mouth
    triangles = {p.name: len(p.indices) for p in adaptive.topology()}
    assert triangles["face"] < 1.1 * {p.name: len(p.indices) for p in uniform.topology()}["face"]


def test_a_smaller_picture_gets_fewer_triangles() -> None:
    """The distance tolerance is in pixels (the angle one is not: shading shows at any size)."""
    animator = fitted(tessellation=64)
    portrait = {p.name: len(p.indices) for p in animator.topology()}
    animator.set_pixel_size(pixel_size(ViewConfig(size=(160, 160), camera=CameraConfig(distance=0.58))))
    thumbnail = {p.name: len(p.indices) for p in animator.topology()}
    assert thumbnail["scalp"] < 0.8 * portrait["scalp"]
    assert thumbnail["face"] < portrait["face"]
    mesh = animator.mesh_at(0.0)
    assert [len(v) for v in mesh.vertices] == [p.vertex_count for p in animator.topology()]


@pytest.mark.slow
@pytest.mark.skipif(os.environ.get("MIMIKA_SKIP_GL") == "1", reason="no OpenGL")
def test_the_default_picture_stays_within_the_guard_of_the_reference() -> None:
    """Issue 25's picture guard: every viseme and emotion, front and three-quarter, within
    1.2/255 of the uniform tessellation at 120 (tools/picture_guard.py prints the table)."""
    sys.path.insert(0, str(ROOT / "tools"))
    from picture_guard import BAR, differences

    found = differences("default")
    worst = max(found, key=lambda d: d.mean)
    assert worst.mean <= BAR, f"{worst.label} yaw {worst.yaw}: {worst.mean:.3f}/255"
    assert all(d.pixels > 50_000 for d in found)  # the head fills the frame


def nearest_gap(points: np.ndarray, others: np.ndarray) -> np.ndarray:
    return np.sqrt(((points[:, None, :3] - others[None, :, :3]) ** 2).sum(-1)).min(1)


def test_the_decimated_teeth_follow_the_jaw_as_the_originals_do() -> None:
    """Each reduced vertex moves by the mean of the original vertices collapsed into it: posed
    with the jaw open, the decimated teeth and gums keep as close to the posed originals as
    they are in the neutral pose, with the share of the triangles the default asks for."""
    adaptive, whole = fitted(tessellation=48), fitted(tessellation=48, detail="uniform")
    names = [p.name for p in adaptive.topology()]
    neutral = dict(zip(names, whole.mesh_at(0.0).vertices, strict=True))
    for animator in (adaptive, whole):
        animator.bind(pose_track({"aa": 1.0}))
    reduced = dict(zip(names, adaptive.mesh_at(SETTLE_S).vertices, strict=True))
    original = dict(zip(names, whole.mesh_at(SETTLE_S).vertices, strict=True))
    for name in ("teeth", "gums"):
        ours = {p.name: p for p in adaptive.topology()}[name]
        theirs = {p.name: p for p in whole.topology()}[name]
        assert len(ours.indices) <= (adaptive.config.mesh_share + 0.01) * len(theirs.indices)
        rest = adaptive.mesh_neutral(name)
        assert np.median(np.linalg.norm(reduced[name][:, :3] - rest[:, :3], axis=1)) > 1e-3  # it moved
        before = np.percentile(nearest_gap(rest, neutral[name]), 90)
        after = np.percentile(nearest_gap(reduced[name], original[name]), 90)
        assert after < before + 3e-4, (name, before, after)


def test_a_warm_start_loads_the_seams_and_the_detail_it_computed_before(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The welds and the error trees come back from the set-up cache as they were made, and a
    torn entry is computed again rather than trusted."""
    monkeypatch.setenv("MIMIKA_CACHE_DIR", str(tmp_path))
    cold = fitted(tessellation=32)
    (entry,) = (tmp_path / "nurbs-setup").glob("*.npz")
    warm = fitted(tessellation=32)
    for (_, _, a), (_, _, b) in zip(cold._welds, warm._welds, strict=True):
        np.testing.assert_array_equal(a.basis, b.basis)
        np.testing.assert_array_equal(a.vertex, b.vertex)
    assert [len(p.indices) for p in cold.topology()] == [len(p.indices) for p in warm.topology()]
    cold.bind(pose_track({"aa": 1.0}))
    warm.bind(pose_track({"aa": 1.0}))
    for a, b in zip(cold.mesh_at(SETTLE_S).vertices, warm.mesh_at(SETTLE_S).vertices, strict=True):
        np.testing.assert_array_equal(a, b)
    entry.write_bytes(entry.read_bytes()[:100])  # torn
    again = fitted(tessellation=32)
    assert [len(p.indices) for p in again.topology()] == [len(p.indices) for p in cold.topology()]


def test_a_thumbnail_decimates_the_teeth_to_a_few_triangles_and_poses_them() -> None:
    """At a 64x64 picture's pixel size the simplification drops some vertices altogether:
    they count for no cluster, and the few triangles left pose with finite vertices."""
    a = fitted(tessellation=32)
    a.set_pixel_size(a._pixel_size * 10)
    sizes = {p.name: len(p.indices) for p in a.topology()}
    assert 0 < sizes["teeth"] < 200 and 0 < sizes["gums"] < 200
    a.bind(pose_track({"aa": 1.0}))
    assert all(np.isfinite(v).all() for v in a.mesh_at(SETTLE_S).vertices)
