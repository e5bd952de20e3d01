"""Mapping a frontal photo onto the face (PAPER.md section 3).

Texture coordinates are fixed per vertex of the uniform tessellation of the neutral
surface: each vertex takes the photo's pixel straight in front of it (projection
onto the face's plane, z dropped), so the photo deforms with the face.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mimika.pipeline.api import ConfigError

MAX_SIDE = 2048


def photo_texture(path: Path, neutral_points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(texture uint8 (H, W, 3), uv float32 (N, 2)) for a frontal photo framing the head.

    The photo's frame is taken to be the bounding box of the front half of the head
    (x across, y up), so a photo cropped to the head maps eye to eye.
    """
    try:
        from PIL import Image, UnidentifiedImageError
    except ImportError as exc:  # Pillow is a dependency, but say so plainly if it is missing
        raise ConfigError(f"animator.texture: Pillow is needed to read '{path}'") from exc
    try:
        with Image.open(path) as image:
            image = image.convert("RGB")
            if max(image.size) > MAX_SIDE:
                image.thumbnail((MAX_SIDE, MAX_SIDE))
            texture = np.asarray(image, dtype=np.uint8).copy()
    except FileNotFoundError:
        raise ConfigError(f"animator.texture: photo '{path}' does not exist") from None
    except (UnidentifiedImageError, OSError) as exc:
        raise ConfigError(f"animator.texture: '{path}' is not a readable image ({exc})") from None
    return texture, project_uv(neutral_points)


def project_uv(points: np.ndarray) -> np.ndarray:
    """Orthographic projection of vertices onto the face plane, normalised to the front's bounds."""
    front = points[points[:, 2] > 0.0]
    lo = front[:, :2].min(axis=0)
    hi = front[:, :2].max(axis=0)
    uv = (points[:, :2] - lo) / (hi - lo)
    return np.clip(uv, 0.0, 1.0).astype(np.float32)
