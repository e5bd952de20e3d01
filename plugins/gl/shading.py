"""The GL renderers' shading for renderers elsewhere: the registry's "shading" named "glsl"."""

from __future__ import annotations

import numpy as np

from mimika.pipeline.api import LightsConfig, Mesh, PartTopology, ViewConfig

from . import occlusion, shaders
from .scene import light_uniforms


class GlslShading:
    """What the web page needs to shade the head as the GL renderers do."""

    def sources(self) -> dict[str, str]:
        """The head's GLSL (desktop GLSL 3.30) by name; plugins/web converts it to GLSL ES 3.00."""
        return {
            "surface_vertex": shaders.SURFACE_VERTEX,
            "surface_fragment": shaders.SURFACE_FRAGMENT,
            "trimmed_fragment": shaders.TRIMMED_FRAGMENT,
            "eye_fragment": shaders.EYE_FRAGMENT,
            "tooth_fragment": shaders.TOOTH_FRAGMENT,
            "strands_fragment": shaders.STRANDS_FRAGMENT,
            "fxaa_fragment": shaders.FXAA_FRAGMENT,
            "screen_vertex": shaders.SCREEN_VERTEX,
        }

    def light_uniforms(self, lights: LightsConfig) -> dict[str, float | tuple[float, ...]]:
        """The light uniforms GLScene sets for a LightsConfig."""
        return light_uniforms(lights)

    def bake_occlusion(
        self, parts: tuple[PartTopology, ...], mesh: Mesh, view: ViewConfig
    ) -> list[np.ndarray]:
        """Per-vertex ambient occlusion (N,) float32 per part, as the GL renderers bake it from
        the first frame they draw (`mesh`). Needs an OpenGL context (EGL): llvmpipe will do,
        about a second once."""
        from .offscreen import Offscreen

        key = occlusion.parts_key(parts, mesh.vertices)
        if occlusion.cached(key) is None:  # drawing the mesh once bakes it (and caches it)
            offscreen = Offscreen(parts, view.model_copy(update={"occlusion": True}))
            try:
                offscreen.render(mesh)
            finally:
                offscreen.release()
        baked = occlusion.cached(key)
        if baked is None:
            raise RuntimeError("the scene did not bake occlusion")
        return [np.asarray(values, np.float32) for values in occlusion.own_or_baked(parts, baked)]
