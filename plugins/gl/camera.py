"""The camera's matrices (its settings, ViewConfig, are the framework's: pipeline/view.py).

Matrices are numpy row-major in the maths convention (column vectors, translation
in m[:3, 3]); they are transposed only when uploaded to GL.
"""

from __future__ import annotations

import math

import numpy as np

from mimika.pipeline.api import CameraConfig, LightConfig, LightsConfig, ViewConfig

__all__ = [
    "CameraConfig",
    "LightConfig",
    "LightsConfig",
    "ViewConfig",
    "look_at",
    "perspective",
    "view_matrix",
]

Vec3 = tuple[float, float, float]


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    forward = target - eye
    forward = forward / np.linalg.norm(forward)
    side = np.cross(forward, up)
    if np.linalg.norm(side) < 1e-9:  # looking straight up or down
        side = np.cross(forward, np.array([0.0, 0.0, -1.0]))
    side = side / np.linalg.norm(side)
    true_up = np.cross(side, forward)
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = side, true_up, -forward
    view[:3, 3] = -view[:3, :3] @ eye
    return view


def perspective(fov_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    f = 1.0 / math.tan(math.radians(fov_deg) / 2.0)
    proj = np.zeros((4, 4))
    proj[0, 0] = f / aspect
    proj[1, 1] = f
    proj[2, 2] = (far + near) / (near - far)
    proj[2, 3] = 2.0 * far * near / (near - far)
    proj[3, 2] = -1.0
    return proj


def view_matrix(camera: CameraConfig) -> np.ndarray:
    yaw, pitch = math.radians(camera.yaw), math.radians(camera.pitch)
    target = np.asarray(camera.target, dtype=np.float64)
    offset = camera.distance * np.array(
        [math.sin(yaw) * math.cos(pitch), math.sin(pitch), math.cos(yaw) * math.cos(pitch)]
    )
    return look_at(target + offset, target, np.array([0.0, 1.0, 0.0]))


def projection_matrix(camera: CameraConfig, aspect: float, flip_y: bool = False) -> np.ndarray:
    proj = perspective(camera.fov, aspect, camera.near, camera.far)
    if flip_y:  # draw upside down so that glReadPixels returns rows top first, as images want
        proj = np.diag([1.0, -1.0, 1.0, 1.0]) @ proj
    return proj


def gl_bytes(matrix: np.ndarray) -> bytes:
    """A maths-convention matrix in the column-major float32 layout GLSL reads."""
    return np.ascontiguousarray(matrix.T, dtype=np.float32).tobytes()
