"""The head for the page: the animator's GpuFace model with the renderer's view and the
shading capability's occlusion bake (the registry's "shading" named "glsl", plugins/gl)."""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

from mimika.pipeline.api import GpuFace, Shading, StageError, ViewConfig

log = logging.getLogger(__name__)


def export_model(animator: Any, config: ViewConfig, shading: Shading) -> bytes:
    """The page's model binary; a one-line error where the animator cannot hand its face to
    the GPU."""
    from .renderer import view_header

    if not isinstance(animator, GpuFace):
        raise StageError(
            f"renderer.use web: the animator ({type(animator).__name__}) cannot hand its face to the "
            "page (it is no GpuFace: plugins/nurbs's animator is)"
        )
    return animator.gpu_model(view_header(config, shading), _occlusion(animator, config, shading))


def _occlusion(animator: Any, config: ViewConfig, shading: Shading) -> list[np.ndarray] | None:
    """The GL renderers' per-vertex occlusion, baked from the neutral pose as they bake it
    from their first frame; None (the page shades without) where no OpenGL context opens."""
    if not getattr(config, "occlusion", False):
        return None
    try:
        return shading.bake_occlusion(animator.topology(), animator.mesh_at(0.0), config)
    except Exception as exc:  # no EGL here: the page still draws, a little flatter
        log.warning("web: no ambient occlusion for the page (%s: %s)", type(exc).__name__, exc)
        return None
