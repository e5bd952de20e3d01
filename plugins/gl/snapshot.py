"""`snapshot`: one PNG of a chosen moment, to look at the head; and `render_png` for scripts."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from PIL import Image
from pydantic import Field

from mimika.pipeline.api import Mesh, PartTopology, Renderer, Scene, StageError

from .camera import CameraConfig, ViewConfig
from .files import check_output_file, temporary_sibling
from .offscreen import Offscreen

PNG = (".png",)


def save_png(image: np.ndarray, path: Path, compress_level: int = 6) -> None:
    """Write atomically: a temporary file next to `path`, renamed over it."""
    tmp = temporary_sibling(path)
    try:
        Image.fromarray(image).save(tmp, format="PNG", compress_level=compress_level)
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise StageError(f"cannot write '{path}': {exc.strerror or exc}") from None


def render_png(
    parts: tuple[PartTopology, ...],
    mesh: Mesh,
    path: str | Path,
    size: tuple[int, int] = (512, 512),
    camera: CameraConfig | None = None,
    **view: object,
) -> np.ndarray:
    """Draw one mesh to a PNG file (for looking at a head from a script); returns the image."""
    view.setdefault("samples", 4)  # one picture: quality over speed
    config = ViewConfig(size=size, camera=camera or CameraConfig(), **view)
    path = check_output_file(Path(path), PNG, key="path")
    offscreen = Offscreen(parts, config)
    try:
        image = offscreen.image(mesh)
    finally:
        offscreen.release()
    save_png(image, path)
    return image


class SnapshotRenderer(Renderer["SnapshotRenderer.Config"]):
    """Keeps the frame nearest `at` seconds (default: the middle of the run) and writes it as PNG."""

    writes_file = True

    class Config(ViewConfig):
        path: Path = Path("snapshot.png")
        samples: int | None = Field(4, ge=0, le=16)
        """One picture: 4x multisampling even on a software rasterizer."""
        at: float | None = None
        """Seconds into the run; None: half the scene's duration (the first frame if open-ended)."""

    def open(self, scene: Scene) -> None:
        self.path = check_output_file(self.context.resolve(self.config.path), PNG)
        at = self.config.at if self.config.at is not None else (scene.duration or 0.0) / 2.0
        if scene.duration is not None:  # the last frame starts one frame before the end
            at = min(at, max(0.0, scene.duration - 1.0 / self.config.fps))
        self.at = at
        self.window = 0.5 / self.config.fps + 1e-9
        """Frames further than this from `at` are not drawn at all (a known duration has one nearer)."""
        self.open_ended = scene.duration is None
        self.offscreen: Offscreen | None = Offscreen(scene.parts, self.config)
        self.best: tuple[float, np.ndarray] | None = None

    def draw(self, mesh: Mesh, time: float) -> None:
        if not self.open_ended and abs(time - self.at) > self.window:
            return
        if self.best is not None and abs(time - self.at) >= abs(self.best[0] - self.at):
            return
        assert self.offscreen is not None, "draw() after close()"
        self.best = (time, self.offscreen.image(mesh))

    def close(self) -> None:
        offscreen = getattr(self, "offscreen", None)
        if offscreen is None:
            return
        offscreen.release()
        self.offscreen = None
        if self.best is not None:
            save_png(self.best[1], self.path)
