"""The `null` renderer: draws nothing, keeps statistics that tests and benchmarks compare."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mimika.pipeline.api import BuildContext, Mesh, Renderer, Scene


@dataclass
class FrameStats:
    frames: int = 0
    first_time: float | None = None
    last_time: float | None = None
    hash: Any = field(default_factory=hashlib.sha256, repr=False)
    vertex_min: np.ndarray | None = field(default=None, repr=False)
    vertex_max: np.ndarray | None = field(default=None, repr=False)

    @property
    def digest(self) -> str:
        """SHA-256 over every frame's time, vertex data and model matrix: equal runs, equal digests."""
        return self.hash.hexdigest()


class NullRenderer(Renderer[Renderer.Config]):
    def __init__(
        self, config: NullRenderer.Config | None = None, context: BuildContext | None = None
    ) -> None:
        super().__init__(config, context)
        self.stats = FrameStats()
        self.scene: Scene | None = None

    def open(self, scene: Scene) -> None:
        self.scene = scene
        self.stats = FrameStats()

    def draw(self, mesh: Mesh, time: float) -> None:
        stats = self.stats
        stats.frames += 1
        stats.first_time = time if stats.first_time is None else stats.first_time
        stats.last_time = time
        stats.hash.update(np.float64(time).tobytes())
        stats.hash.update(np.ascontiguousarray(mesh.model).tobytes())
        for vertices in mesh.vertices:
            stats.hash.update(np.ascontiguousarray(vertices).tobytes())
            low, high = vertices[:, :3].min(axis=0), vertices[:, :3].max(axis=0)
            stats.vertex_min = low if stats.vertex_min is None else np.minimum(stats.vertex_min, low)
            stats.vertex_max = high if stats.vertex_max is None else np.maximum(stats.vertex_max, high)
