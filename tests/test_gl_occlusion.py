"""Baked ambient occlusion: open surfaces stay lit, a crevice darkens, bakes are kept."""

from __future__ import annotations

import numpy as np
import pytest

from mimika.pipeline.api import CACHE_ENV
from mimika.pipeline.scene import Mesh
from mimika.plugins.gl import occlusion
from mimika.plugins.gl.camera import CameraConfig, ViewConfig
from mimika.plugins.gl.offscreen import Offscreen
from mimika.plugins.gl.shapes import sphere_vertices, uv_sphere_topology

ROWS = 32


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "cache"))
    occlusion._CACHE.clear()


def two_spheres() -> tuple[tuple, Mesh]:
    """A head-sized sphere with a small one pressed against its front (+z)."""
    big, small = sphere_vertices(ROWS, ROWS, radius=0.12), sphere_vertices(ROWS, ROWS, radius=0.05)
    small[:, 2] += 0.17
    parts = (uv_sphere_topology(ROWS, ROWS, name="head"), uv_sphere_topology(ROWS, ROWS, name="ball"))
    return parts, Mesh(vertices=(big, small))


def bake(parts, mesh) -> list[np.ndarray]:
    offscreen = Offscreen(parts, ViewConfig(size=(32, 32), camera=CameraConfig(distance=0.6)))
    try:
        offscreen.image(mesh)
        key = occlusion.parts_key(parts, mesh.vertices)
        found = occlusion.cached(key)
        assert found is not None
        return found
    finally:
        offscreen.release()


def test_a_convex_surface_is_open_and_a_crevice_darkens():
    parts, mesh = two_spheres()
    head, ball = bake(parts, mesh)
    assert head.shape == (ROWS * ROWS,) and head.dtype == np.float32
    normals = mesh.vertices[0][:, 3:]
    front = normals[:, 2] > 0.95  # the big sphere's cap that faces the small one
    back = normals[:, 2] < -0.5
    assert head[back].max() < 0.05  # nothing but sky behind
    assert head[front].mean() > 0.3  # the ball covers much of the sky there
    assert ball[mesh.vertices[1][:, 5] < -0.95].mean() > 0.3  # and the head the ball's
    lone = bake((parts[0],), Mesh(vertices=(mesh.vertices[0],)))[0]
    assert lone.max() < 0.05  # a sphere alone occludes nothing of itself


def test_a_part_that_does_not_occlude_is_shaded_but_shades_nothing():
    """The lash cards' way: their strands are finer than the bake's maps."""
    from dataclasses import replace

    parts, mesh = two_spheres()
    head, ball = bake((parts[0], replace(parts[1], occludes=False)), mesh)
    front = mesh.vertices[0][:, 5] > 0.95
    assert head[front].max() < 0.05  # the ball no longer covers the head's sky
    assert ball[mesh.vertices[1][:, 5] < -0.95].mean() > 0.3  # the head still covers the ball's


def test_a_bake_is_kept_on_disk_and_read_back(tmp_path):
    parts, mesh = two_spheres()
    first = bake(parts, mesh)
    assert list((tmp_path / "cache" / "occlusion").glob("*.npz"))
    occlusion._CACHE.clear()
    key = occlusion.parts_key(parts, mesh.vertices)
    again = occlusion.cached(key)
    assert again is not None and all(np.array_equal(a, b) for a, b in zip(first, again, strict=True))


def test_a_torn_cache_file_is_baked_again(tmp_path):
    parts, mesh = two_spheres()
    key = occlusion.parts_key(parts, mesh.vertices)
    folder = tmp_path / "cache" / "occlusion"
    folder.mkdir(parents=True)
    (folder / f"{key}.npz").write_bytes(b"not a zip")
    assert occlusion.cached(key) is None
    head, _ = bake(parts, mesh)
    assert head.max() > 0.3


def test_occlusion_darkens_the_drawn_crevice():
    parts, mesh = two_spheres()
    view = {"size": (64, 64), "camera": CameraConfig(distance=0.6, yaw=90), "background": (0, 0, 0)}
    images = []
    for baked in (True, False):
        offscreen = Offscreen(parts, ViewConfig(occlusion=baked, antialias="none", **view))
        try:
            images.append(offscreen.image(mesh).astype(int))
        finally:
            offscreen.release()
    shaded, plain = images
    assert (shaded.sum(axis=2) <= plain.sum(axis=2) + 3).all()  # occlusion only darkens
    assert (plain.sum(axis=2) - shaded.sum(axis=2)).max() > 30  # and darkens the crevice


def test_a_part_with_its_own_occlusion_keeps_it():
    """The teeth's way (PartTopology.occlusion): the renderer and the page's export shade it
    with its own instead of the bake's, which stays in the cache as baked."""
    from dataclasses import replace

    from mimika.plugins.gl.shading import GlslShading

    parts, mesh = two_spheres()
    own = np.linspace(0.0, 0.75, ROWS * ROWS, dtype=np.float32)
    parts = (parts[0], replace(parts[1], occlusion=own))
    offscreen = Offscreen(parts, ViewConfig(size=(32, 32), camera=CameraConfig(distance=0.6)))
    try:
        offscreen.image(mesh)
        assert offscreen.ctx is not None
        with offscreen.ctx:
            drawn = [np.frombuffer(p.occlusion.read(), np.float32) for p in offscreen.scene.parts]
    finally:
        offscreen.release()
    head, ball = occlusion.cached(occlusion.parts_key(parts, mesh.vertices))
    assert np.array_equal(drawn[1], own) and not np.allclose(ball, own)
    assert np.array_equal(drawn[0], head) and head[mesh.vertices[0][:, 5] > 0.95].mean() > 0.3
    shipped = GlslShading().bake_occlusion(parts, mesh, ViewConfig(size=(64, 64)))
    assert np.array_equal(shipped[1], own) and np.array_equal(shipped[0], head)


def grid(side: int, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """A flat grid's points and its triangles (two a cell)."""
    x, y = np.meshgrid(np.arange(side) * spacing, np.arange(side) * spacing, indexing="ij")
    points = np.stack([x.ravel(), y.ravel(), np.zeros(side * side)], 1)
    i = np.arange(side - 1)[:, None] * side + np.arange(side - 1)[None, :]
    a, b, c, d = i.ravel(), i.ravel() + side, i.ravel() + 1, i.ravel() + side + 1
    return points, np.concatenate([np.stack([a, b, c], 1), np.stack([c, b, d], 1)])


def test_smoothing_takes_the_bakes_steps_out_and_keeps_a_cavitys_rim():
    """The bake's noise (steps of a twentieth between neighbours, which long triangles drew as
    streaks down the neck) is averaged away; a cavity's rim (a jump of 0.5) and values across
    a long edge are not averaged with it."""
    points, triangles = grid(24, 1e-3)
    rng = np.random.default_rng(3)
    noisy = 0.3 + 0.05 * rng.integers(-1, 2, len(points))
    flat = occlusion.smoothed(noisy, points, triangles)
    assert np.std(flat) < 0.4 * np.std(noisy) and abs(flat.mean() - noisy.mean()) < 0.01
    rim = np.where(points[:, 0] < 0.012, 0.3, 0.8)
    kept = occlusion.smoothed(rim, points, triangles)
    assert np.abs(kept - rim).max() < 0.05
    far, far_triangles = grid(6, 1e-2)  # 10 mm apart: another place on the surface
    spread = np.where(np.arange(len(far)) % 2 == 0, 0.3, 0.4)
    assert np.abs(occlusion.smoothed(spread, far, far_triangles) - spread).max() < 1e-3
