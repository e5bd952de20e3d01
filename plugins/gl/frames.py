"""`frames`: numbered PNGs (frame_000000.png, ...) into a folder, for tools and tests."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
from pydantic import Field

from mimika.pipeline.api import ConfigError, Mesh, Renderer, Scene, StageError

from .camera import ViewConfig
from .files import check_writable_dir, umask
from .offscreen import Offscreen
from .snapshot import save_png


def frame_name(index: int) -> str:
    return f"frame_{index:06d}.png"


class FramesRenderer(Renderer["FramesRenderer.Config"]):
    """Writes into a hidden folder beside `path` and renames it to `path` on close, so a
    failed run leaves no half set of frames under the final name."""

    writes_file = True

    class Config(ViewConfig):
        path: Path = Path("frames")
        """The folder to create; it must not exist yet, or be empty."""
        compress_level: int = Field(1, ge=0, le=9)
        """PNG zlib level: 1 is fast and still lossless."""

    def open(self, scene: Scene) -> None:
        self.path = self.context.resolve(self.config.path)
        if self.path.suffix.lower() in (".png", ".mp4", ".webm"):
            raise ConfigError(f"renderer.path: '{self.path}' names a file; frames go into a folder")
        check_writable_dir(self.path.parent, "renderer.path", self.path)
        if self.path.exists() and (not self.path.is_dir() or any(self.path.iterdir())):
            raise ConfigError(f"renderer.path: '{self.path}' exists and is not an empty folder")
        self.tmp: Path | None = Path(
            tempfile.mkdtemp(prefix=f".{self.path.name}.", suffix=".part", dir=self.path.parent)
        )
        os.chmod(self.tmp, 0o777 & ~umask())  # mkdtemp makes it private
        self.offscreen: Offscreen | None = Offscreen(scene.parts, self.config)
        w, h = self.config.size
        self.image = np.empty((h, w, 3), dtype=np.uint8)
        self.count = 0

    def draw(self, mesh: Mesh, time: float) -> None:
        offscreen, tmp = self.offscreen, self.tmp
        assert offscreen is not None and tmp is not None, "draw() after close()"
        offscreen.render(mesh)
        offscreen.read_into(self.image)
        save_png(self.image, tmp / frame_name(self.count), self.config.compress_level)
        self.count += 1

    def abort(self) -> None:
        self._release()
        tmp = getattr(self, "tmp", None)
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
            self.tmp = None

    def close(self) -> None:
        tmp = getattr(self, "tmp", None)
        if tmp is None:
            return
        self._release()
        try:
            if self.path.is_dir():
                self.path.rmdir()  # checked empty at open
            tmp.rename(self.path)
        except OSError as exc:
            shutil.rmtree(tmp, ignore_errors=True)
            raise StageError(f"cannot move the frames to '{self.path}': {exc.strerror or exc}") from None
        self.tmp = None

    def _release(self) -> None:
        offscreen = getattr(self, "offscreen", None)
        if offscreen is not None:
            offscreen.release()
            self.offscreen = None
