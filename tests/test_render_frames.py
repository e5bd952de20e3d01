"""Frames renderer: numbered PNGs appear only when the run completes."""

from __future__ import annotations

import os

import numpy as np
import pytest
from PIL import Image

from mimika.pipeline.errors import ConfigError
from mimika.pipeline.plugins import load_registry
from mimika.pipeline.scene import Mesh, Scene
from mimika.plugins.gl.camera import CameraConfig
from mimika.plugins.gl.frames import FramesRenderer
from mimika.plugins.gl.shapes import sphere_vertices, uv_sphere_topology

ROWS = 24


def renderer_for(path, **config) -> FramesRenderer:
    cls = load_registry().get("renderer", "frames").factory
    return cls(cls.Config(path=path, size=(48, 40), camera=CameraConfig(distance=0.5), **config))


def test_frames_are_numbered_pngs_of_the_head(tmp_path):
    out = tmp_path / "frames"
    renderer = renderer_for(out)
    renderer.open(Scene(parts=(uv_sphere_topology(ROWS, ROWS),), duration=0.1))
    for i in range(3):
        renderer.draw(Mesh(vertices=(sphere_vertices(ROWS, ROWS, mouth_open=i / 2),)), i / 30)
        assert not out.exists()  # nothing under the final name until close
    renderer.close()
    names = sorted(p.name for p in out.iterdir())
    assert names == ["frame_000000.png", "frame_000001.png", "frame_000002.png"]
    images = [np.asarray(Image.open(out / n)) for n in names]
    assert all(image.shape == (40, 48, 3) for image in images)
    assert images[0].std() > 10  # not a blank frame
    # the mouth moved (the dent keeps the sphere's normals, so only its depth and silhouette show)
    assert np.abs(images[0].astype(int) - images[2]).max() > 5
    assert sorted(p.name for p in tmp_path.iterdir()) == ["frames"]
    mask = os.umask(0o022)
    os.umask(mask)
    assert out.stat().st_mode & 0o777 == 0o777 & ~mask
    assert (out / names[0]).stat().st_mode & 0o777 == 0o666 & ~mask


def test_aborted_run_leaves_nothing(tmp_path):
    renderer = renderer_for(tmp_path / "frames")
    renderer.open(Scene(parts=(uv_sphere_topology(ROWS, ROWS),)))
    renderer.draw(Mesh(vertices=(sphere_vertices(ROWS, ROWS),)), 0.0)
    renderer.abort()
    assert list(tmp_path.iterdir()) == []


def test_existing_non_empty_folder_is_refused(tmp_path):
    out = tmp_path / "frames"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    with pytest.raises(ConfigError, match="is not an empty folder"):
        renderer_for(out).open(Scene(parts=(uv_sphere_topology(ROWS, ROWS),)))
    with pytest.raises(ConfigError, match="does not exist"):
        renderer_for(tmp_path / "a" / "b").open(Scene(parts=(uv_sphere_topology(ROWS, ROWS),)))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["frames"]
