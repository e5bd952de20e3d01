"""The `web` renderer: draws nothing here; each frame it sends the page the pose's numbers.

The live driver calls draw() at `live.fps` with the media time the frame is for; the
page gets that time and the frame's few dozen numbers (frames.py) and draws the head
itself. What is sent and to whom is the server's business (glue.py attaches a
publisher); without one (a profile run outside `mimika serve`) frames go nowhere.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from pydantic import Field

from mimika.pipeline.api import GpuFace, Mesh, Renderer, Scene, Shading, ViewConfig

from .frames import frame_message


def view_header(config: ViewConfig, shading: Shading) -> dict[str, Any]:
    """What the page needs of the view: camera, lights as uniforms, background, culling."""
    camera = config.camera
    return {
        "camera": {
            "distance": camera.distance, "yaw": camera.yaw, "pitch": camera.pitch, "fov": camera.fov,
            "target": list(camera.target), "near": camera.near, "far": camera.far,
        },
        "lights": {name: _plain(value) for name, value in shading.light_uniforms(config.lights).items()},
        "background": list(config.background),
        "cull_back_faces": config.cull_back_faces,
        "size": list(config.size),
        "title": getattr(config, "title", "Mimika"),
    }  # fmt: skip


def _plain(value: Any) -> Any:
    return [float(v) for v in value] if isinstance(value, (tuple, list)) else float(value)


Publish = Callable[[bytes], None]


class WebRenderer(Renderer["WebRenderer.Config"]):
    """Sends each frame's pose numbers to the page (through the publisher `serve` attaches)."""

    class Config(ViewConfig):
        """The page's camera, lights and background, as the GL renderers take them; `size` is
        only the offline comparison's (the page fits its window)."""

        title: str = "Mimika"
        """The page's title."""
        lead: float = Field(0.2, ge=0.0, le=1.0)
        """Seconds ahead of the render loop's time each frame is posed for: the page keeps
        frames until it hears their time, so a page whose main thread is busy drawing
        (software WebGL) still has the frame for the moment it draws. Keep it under
        `live.horizon` (0.25 s), how far ahead the mapper writes blinks and glances."""

    animator: GpuFace | None = None
    publish: Publish | None = None
    clock: Callable[[], float] | None = None
    frames_sent = 0

    def attach(self, animator: Any, publish: Publish, clock: Callable[[], float]) -> None:
        """Send frames of `animator`'s pose through `publish`, stamped with `clock()`."""
        self.animator, self.publish, self.clock = animator, publish, clock

    @property
    def shading(self) -> Shading:
        """The GL renderers' shading (GLSL, light uniforms, occlusion), from the registry."""
        return self.context.capability("shading", "glsl")()

    def open(self, scene: Scene) -> None:
        self.frames_sent = 0

    needs_mesh = False  # the page tessellates on its GPU: the live loop calls draw_pose

    def draw(self, mesh: Mesh, time: float) -> None:
        self.draw_pose(time)

    def draw_pose(self, time: float) -> None:
        """Called in the render loop's thread, so the animator is not shared with another."""
        if self.publish is None or self.animator is None or self.clock is None:
            return
        ahead = time + self.config.lead
        values = self.animator.gpu_frame(self.animator.weights_at(ahead))
        self.publish(frame_message(ahead, self.clock(), np.asarray(values)))
        self.frames_sent += 1

    def close(self) -> None:
        self.publish = None
