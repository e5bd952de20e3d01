"""The still layer (plugins/gl/still.py): a part that stands still in the world is drawn once
per view and its pixels kept, and the frames are the frames every part drawn each time gives,
while the head turns in front of it, after a new camera, over a background image."""

from __future__ import annotations

import dataclasses

import numpy as np
from PIL import Image

from mimika.pipeline.api import Mesh
from mimika.plugins.gl.camera import CameraConfig, ViewConfig
from mimika.plugins.gl.offscreen import Offscreen
from mimika.plugins.gl.shapes import sphere_vertices, uv_sphere_topology

ROWS = 24
SIZE = (96, 96)
BODY = (0.2, 0.35, 0.8)


def parts(still: bool):
    head = uv_sphere_topology(ROWS, ROWS)
    body = dataclasses.replace(uv_sphere_topology(ROWS, ROWS, name="body", color=BODY), still=still)
    return head, body


def turned(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    model = np.eye(4)
    model[0, 0], model[0, 2], model[2, 0], model[2, 2] = c, s, -s, c
    model[:3, 3] = (0.02 * s, 0.01 * s, 0.0)
    return model.astype(np.float32)


def frame(yaw: float) -> Mesh:
    """The head turned by `yaw`, the body below it where it is, under the inverse of the
    head's matrix (as the animator hands a bust over)."""
    model = turned(yaw)
    body = sphere_vertices(ROWS, ROWS, radius=0.16)
    body[:, 1] -= 0.2
    inverse = np.linalg.inv(model.astype(np.float64))
    still = np.empty_like(body)
    still[:, :3] = body[:, :3] @ inverse[:3, :3].T.astype(np.float32) + inverse[:3, 3].astype(np.float32)
    still[:, 3:] = body[:, 3:] @ inverse[:3, :3].T.astype(np.float32)
    return Mesh((sphere_vertices(ROWS, ROWS, radius=0.1), still), model=model)


def frames(still: bool, **view) -> tuple[list[np.ndarray], int]:
    """Frames of a turning head, a new camera half-way; and how many still layers were drawn."""
    offscreen = Offscreen(parts(still), ViewConfig(size=SIZE, camera=CameraConfig(distance=0.9), **view))
    layers = set()
    try:
        out = []
        for k, yaw in enumerate(np.linspace(-0.5, 0.5, 6)):
            if k == 3:
                offscreen.set_camera(CameraConfig(distance=0.8, yaw=10.0))
            out.append(offscreen.image(frame(float(yaw))).astype(int))
            if offscreen.scene._still_layer is not None:
                layers.add(id(offscreen.scene._still_layer))
        return out, len(layers)
    finally:
        offscreen.release()


def assert_same_frames(kept: list[np.ndarray], drawn: list[np.ndarray]) -> None:
    for k, (a, b) in enumerate(zip(kept, drawn, strict=True)):
        assert np.abs(a - b).max() <= 2, f"frame {k}: {np.abs(a - b).max()} off"
    # the body shows, and the head turns in front of it: the test sees both
    assert any((np.abs(f - np.array(BODY) * 255).max(-1) < 60).sum() > 200 for f in drawn)
    assert np.abs(drawn[0] - drawn[2]).max() > 40


def test_a_still_part_is_drawn_once_per_view_and_the_frames_do_not_change() -> None:
    kept, layers = frames(still=True)
    drawn, none = frames(still=False)
    assert (layers, none) == (2, 0)  # one for each camera; none without a still part
    assert_same_frames(kept, drawn)


def test_the_still_layer_keeps_a_background_image(tmp_path) -> None:
    picture = np.zeros((16, 16, 3), np.uint8)
    picture[:, :8] = (0, 180, 0)
    picture[:, 8:] = (180, 180, 0)
    Image.fromarray(picture).save(tmp_path / "bg.png")
    kept, _ = frames(still=True, background_image=tmp_path / "bg.png")
    drawn, _ = frames(still=False, background_image=tmp_path / "bg.png")
    assert_same_frames(kept, drawn)
    assert abs(kept[-1][2, 2] - (0, 180, 0)).max() <= 3


def test_multisampled_frames_keep_the_still_layer_too() -> None:
    kept, layers = frames(still=True, samples=4)
    drawn, _ = frames(still=False, samples=4)
    assert layers == 2
    assert_same_frames(kept, drawn)


def test_the_bust_stands_still() -> None:
    from mimika.pipeline.plugins import load_registry
    from mimika.pipeline.stages import BuildContext
    from mimika.plugins.nurbs.animator import NurbsAnimator

    animator = NurbsAnimator(NurbsAnimator.Config(model="ict"), BuildContext(registry=load_registry()))
    still = {p.name for p in animator.topology() if p.still}
    assert still == {"bust"}
