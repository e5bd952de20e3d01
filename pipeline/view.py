"""The camera, lights and view every drawing renderer's Config shares: the GL renderers and
the web page draw the same head from the same settings, and a third-party renderer takes them
too (its Config subclasses ViewConfig)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator

from .stages import Renderer, StageConfig

MIN_SIDE = 16
MAX_SIDE = 8192

Vec3 = tuple[float, float, float]


class CameraConfig(StageConfig):
    """Orbit camera around `target`: yaw turns it to the head's left (+x), pitch raises it."""

    distance: float = Field(0.75, gt=0.0)
    yaw: float = 0.0
    """Degrees; 0 looks at the face (+z side), 35 is a three-quarter view."""
    pitch: float = 0.0
    """Degrees; positive looks down from above."""
    fov: float = Field(30.0, gt=1.0, lt=170.0)
    """Vertical field of view in degrees."""
    target: Vec3 = (0.0, 0.0, 0.0)
    near: float = Field(0.01, gt=0.0)
    far: float = Field(20.0, gt=0.0)


class LightConfig(StageConfig):
    """A directional light; `direction` points from the surface toward the light, in camera space."""

    direction: Vec3
    color: Vec3 = (1.0, 1.0, 1.0)
    intensity: float = Field(1.0, ge=0.0)


class LightsConfig(StageConfig):
    key: LightConfig = LightConfig(direction=(0.55, 0.6, 0.8), color=(1.0, 0.97, 0.92), intensity=1.0)
    fill: LightConfig = LightConfig(direction=(-0.7, 0.1, 0.6), color=(0.85, 0.9, 1.0), intensity=0.35)
    rim: LightConfig = LightConfig(direction=(0.0, 0.3, -1.0), color=(1.0, 1.0, 1.0), intensity=0.35)
    """The rim brightens silhouettes (grazing view angles) rather than lighting from a direction."""
    ambient: float = Field(0.12, ge=0.0)


def _check_size(value: tuple[int, int]) -> tuple[int, int]:
    """A ValueError, which the profile loader reports on one line with the file and key."""
    w, h = value
    if not (MIN_SIDE <= w <= MAX_SIDE and MIN_SIDE <= h <= MAX_SIDE):
        raise ValueError(f"{w}x{h} is out of range (each side {MIN_SIDE}..{MAX_SIDE} pixels)")
    return (int(w), int(h))


class ViewConfig(Renderer.Config):
    """What every drawing renderer shares: image size, background, camera, lights, MSAA."""

    size: tuple[int, int] = (640, 640)
    background: Vec3 = (0.16, 0.17, 0.2)
    """RGB 0..1, used where no background image is given."""
    background_image: Path | None = None
    """An image file, scaled to cover the frame."""
    camera: CameraConfig = CameraConfig()
    lights: LightsConfig = LightsConfig()
    samples: int | None = Field(None, ge=0, le=16)
    """Multisampling: samples per pixel (0 or 1: off); None: 4 on a GPU, off on a
    software rasterizer such as llvmpipe, where 4x costs about twice the frame."""
    cull_back_faces: bool = True
    """Skip triangles facing away (the head is closed, CCW outside): half the raster work."""
    antialias: Literal["fxaa", "none"] | None = None
    """Offline renderers (video, frames, snapshot) without multisampling: `fxaa` smooths
    edges with one screen pass over the head's box; None: FXAA for pictures (snapshot,
    frames) and for video on a GPU, none for video on a software rasterizer, where the pass
    costs more than drawing the head (llvmpipe, 640x640: 7-18 ms a frame, tools/bench_face.py
    --fxaa). The window draws without it."""
    occlusion: bool = True
    """Bake ambient occlusion per vertex from the first frame drawn (about 0.3 s once), so
    nostrils, lip corners and eye sockets darken where light cannot reach."""

    @field_validator("size")
    @classmethod
    def _size_in_range(cls, value: tuple[int, int]) -> tuple[int, int]:
        return _check_size(value)


def pixel_size(view: ViewConfig) -> float:
    """Metres a pixel spans at the camera's target: what the eye can tell apart there."""
    camera = view.camera
    return 2.0 * camera.distance * math.tan(math.radians(camera.fov) / 2.0) / view.size[1]


def fit_detail(animator: object, renderer: Renderer) -> None:
    """Tell an animator that fits its triangles to the picture (ScreenDetail) how large the
    renderer's pixels are, before the scene takes its topology."""
    from .capabilities import ScreenDetail

    if isinstance(animator, ScreenDetail) and isinstance(renderer.config, ViewConfig):
        animator.set_pixel_size(pixel_size(renderer.config))
