"""Snapshot renderer and render_png: real EGL drawing, checked by looking at pixels."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image
from pydantic import ValidationError

from mimika.pipeline.errors import ConfigError, StageError
from mimika.pipeline.plugins import load_registry
from mimika.pipeline.scene import Scene
from mimika.plugins.gl.camera import CameraConfig
from mimika.plugins.gl.context import create_headless_context
from mimika.plugins.gl.shapes import (
    head_with_mouth_mesh,
    head_with_mouth_topology,
    sphere_mesh,
    uv_sphere_topology,
)
from mimika.plugins.gl.snapshot import SnapshotRenderer, render_png

BACKGROUND = (0.1, 0.2, 0.3)


def test_render_png_draws_the_sphere_centred_and_lit(tmp_path):
    path = tmp_path / "s.png"
    image = render_png((uv_sphere_topology(),), sphere_mesh(), path, size=(128, 96), background=BACKGROUND)
    saved = np.asarray(Image.open(path))
    assert saved.shape == (96, 128, 3)
    np.testing.assert_array_equal(saved, image)
    bg = np.round(np.array(BACKGROUND) * 255)
    assert np.abs(saved[0, 0] - bg).max() <= 1  # corner is background
    centre = saved[48, 64].astype(int)
    assert np.abs(centre - bg).max() > 60  # the head covers the centre
    # the key light is up and to the right: upper right of the head brighter than lower left
    assert saved[30, 80].sum() > saved[66, 48].sum()


def test_image_rows_are_top_first(tmp_path):
    """The sphere moved up (+y) shows in the upper half of the PNG."""
    mesh = sphere_mesh()
    mesh.model = np.eye(4, dtype=np.float32)
    mesh.model[1, 3] = 0.1
    image = render_png(
        (uv_sphere_topology(),), mesh, tmp_path / "up.png", size=(64, 64), background=(0, 0, 0)
    )
    lit = image.sum(axis=2) > 30
    rows = np.nonzero(lit.any(axis=1))[0]
    assert rows.mean() < 28


def test_snapshot_renderer_keeps_the_frame_nearest_at(tmp_path):
    reg = load_registry()
    cls = reg.get("renderer", "snapshot").factory
    assert cls is SnapshotRenderer and cls.writes_file
    path = tmp_path / "mid.png"
    camera = CameraConfig(distance=0.5)
    renderer = cls(cls.Config(path=path, size=(64, 64), at=0.5, camera=camera))
    renderer.open(Scene(parts=head_with_mouth_topology(24), duration=1.0))
    for i in range(11):
        renderer.draw(head_with_mouth_mesh(24, 1.0 if i == 5 else 0.0, i / 10), i / 10)
    renderer.close()
    renderer.close()
    kept = np.asarray(Image.open(path)).astype(int)
    opened = render_png(
        head_with_mouth_topology(24),
        head_with_mouth_mesh(24, 1.0),
        tmp_path / "o.png",
        size=(64, 64),
        camera=camera,
    )
    closed = render_png(
        head_with_mouth_topology(24),
        head_with_mouth_mesh(24, 0.0),
        tmp_path / "c.png",
        size=(64, 64),
        camera=camera,
    )
    np.testing.assert_array_equal(kept, opened)  # the frame at 0.5 s, the open mouth, was kept
    assert np.abs(kept - closed).max() > 60


def test_bad_sizes_are_refused_naming_the_key():
    for size in [(0, 0), (100000, 100000), (640, 0)]:
        with pytest.raises(ValidationError, match=r"size\n.*out of range"):
            SnapshotRenderer.Config(size=size)


def test_bad_paths_are_config_errors(tmp_path):
    for path, message in [
        (tmp_path / "missing" / "a.png", "does not exist"),
        (tmp_path / "a.jpg", "extension '.jpg'"),
    ]:
        renderer = SnapshotRenderer(SnapshotRenderer.Config(path=path, size=(32, 32)))
        with pytest.raises(ConfigError, match=message):
            renderer.open(Scene(parts=(uv_sphere_topology(8, 8),)))
        renderer.close()
    assert list(tmp_path.iterdir()) == []


def test_missing_egl_is_one_line_stage_error():
    with pytest.raises(StageError, match="no headless OpenGL through EGL") as err:
        create_headless_context(libegl="/nonexistent/libEGL.so.1")
    assert "\n" not in str(err.value)


def test_two_offscreen_contexts_in_one_thread_do_not_mix():
    """Each binds its own context to draw: the older one still draws its own scene."""
    from mimika.plugins.gl.camera import ViewConfig
    from mimika.plugins.gl.offscreen import Offscreen

    a = Offscreen((uv_sphere_topology(16, 16),), ViewConfig(size=(32, 32), background=(1, 0, 0)))
    b = Offscreen((uv_sphere_topology(24, 24),), ViewConfig(size=(48, 48), background=(0, 0, 1)))
    try:
        image_a = a.image(sphere_mesh(16, 16))
        image_b = b.image(sphere_mesh(24, 24))
        again_a = a.image(sphere_mesh(16, 16))
    finally:
        a.release()
        b.release()
    assert tuple(image_a[0, 0]) == (255, 0, 0) and tuple(image_b[0, 0]) == (0, 0, 255)
    np.testing.assert_array_equal(image_a, again_a)


def test_snapshot_draws_only_the_frame_it_keeps(tmp_path):
    drawn = []

    class Counting(SnapshotRenderer):
        def draw(self, mesh, time):
            before = self.best
            super().draw(mesh, time)
            if self.best is not before:
                drawn.append(time)

    for at, expected in [(None, 1.0), (0.33, 0.3), (99.0, 1.9)]:
        drawn.clear()
        path = tmp_path / f"{at}.png"
        renderer = Counting(Counting.Config(path=path, size=(32, 32), fps=10, at=at))
        renderer.open(Scene(parts=(uv_sphere_topology(8, 8),), duration=2.0))
        for i in range(20):
            renderer.draw(sphere_mesh(8, 8), i / 10)
        renderer.close()
        assert drawn == [pytest.approx(expected)] and path.is_file()
