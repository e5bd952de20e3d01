"""A simple stand-in head (a sphere with a mouth that opens) for tests and benchmarks
when no animator is at hand; same layout as the nurbs animator's output."""

from __future__ import annotations

import numpy as np

from mimika.pipeline.api import Mesh, PartTopology


def uv_sphere_topology(
    rows: int = 96, cols: int = 96, name: str = "head", color=(0.85, 0.68, 0.58)
) -> PartTopology:
    """A (rows x cols) grid wrapped around a sphere, CCW seen from outside."""
    r, c = np.meshgrid(np.arange(rows - 1), np.arange(cols - 1), indexing="ij")
    a = (r * cols + c).ravel()
    b, d, e = a + cols, a + 1, a + cols + 1
    indices = np.stack([np.stack([a, b, d], 1), np.stack([d, b, e], 1)], 1).reshape(-1, 3).astype(np.uint32)
    u, v = np.meshgrid(np.linspace(0, 1, cols), np.linspace(0, 1, rows))
    uv = np.stack([u.ravel(), v.ravel()], 1).astype(np.float32)
    return PartTopology(name=name, indices=indices, uv=uv, color=color, specular=0.25, shininess=32.0)


def sphere_vertices(
    rows: int = 96, cols: int = 96, radius: float = 0.12, mouth_open: float = 0.0
) -> np.ndarray:
    """float32 (rows*cols, 6): a sphere whose front-lower area dents inward by `mouth_open`."""
    theta = np.linspace(0.0, np.pi, rows)[:, None]  # from the top (v=0) to the bottom
    phi = np.linspace(-np.pi, np.pi, cols)[None, :]  # around; phi=0 faces +z
    normal = np.stack(
        np.broadcast_arrays(np.sin(theta) * np.sin(phi), np.cos(theta), np.sin(theta) * np.cos(phi)), -1
    )
    # a dark-looking dent where the mouth is: front (+z), below the middle
    mouth = np.exp(-(((theta - 1.95) / 0.12) ** 2) - (phi / 0.35) ** 2)
    rad = radius * (1.0 - 0.35 * mouth_open * mouth)
    position = normal * rad[..., None]
    out = np.empty((rows * cols, 6), dtype=np.float32)
    out[:, :3] = position.reshape(-1, 3)
    out[:, 3:] = normal.reshape(-1, 3)
    return out


def sphere_mesh(rows: int = 96, cols: int = 96, mouth_open: float = 0.0, time: float = 0.0) -> Mesh:
    return Mesh(vertices=(sphere_vertices(rows, cols, mouth_open=mouth_open),), time=time)


MOUTH_CENTRE = np.array([0.0, -0.045, 0.11], dtype=np.float32)


def head_with_mouth_topology(rows: int = 48) -> tuple[PartTopology, PartTopology]:
    """The sphere head plus a dark 'mouth' sphere in front that grows as the mouth opens."""
    mouth = uv_sphere_topology(16, 16, name="mouth", color=(0.12, 0.03, 0.03))
    return uv_sphere_topology(rows, rows), mouth


def head_with_mouth_mesh(rows: int, mouth_open: float, time: float = 0.0) -> Mesh:
    mouth = sphere_vertices(16, 16, radius=0.004 + 0.03 * float(np.clip(mouth_open, 0.0, 1.0)))
    mouth[:, :3] += MOUTH_CENTRE
    return Mesh(vertices=(sphere_vertices(rows, rows), mouth), time=time)
