"""OpenGL renderers: snapshot (PNG), frames (numbered PNGs), video (MP4/WebM), window (live)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from mimika.pipeline.hookspecs import Register, hookimpl

if TYPE_CHECKING:
    import numpy as np

    from mimika.pipeline.scene import Mesh, PartTopology

    from .camera import ViewConfig as ViewConfig


@hookimpl
def mimika_renderers(register: Register) -> None:
    from .frames import FramesRenderer
    from .snapshot import SnapshotRenderer
    from .video import VideoRenderer
    from .window import WindowRenderer

    register("snapshot", SnapshotRenderer)
    register("video", VideoRenderer)
    register("frames", FramesRenderer)
    register("window", WindowRenderer)


@hookimpl
def mimika_commands(cli) -> None:
    from mimika.pipeline.cli.lazy import LazyCommand

    cli.add_command(
        LazyCommand(
            "snapshot",
            "mimika.plugins.gl.commands:snapshot",
            "Contact sheet PNG: neutral front and 3/4, every viseme, every emotion at 100%, labelled.",
        )
    )


def shader_sources() -> dict[str, str]:
    """The head's GLSL (desktop GLSL 3.30) by name, for renderers elsewhere that draw the same
    shading, such as the web page (plugins/web converts it to GLSL ES 3.00 at serve time)."""
    from . import shaders

    return {
        "surface_vertex": shaders.SURFACE_VERTEX,
        "surface_fragment": shaders.SURFACE_FRAGMENT,
        "trimmed_fragment": shaders.TRIMMED_FRAGMENT,
        "eye_fragment": shaders.EYE_FRAGMENT,
        "fxaa_fragment": shaders.FXAA_FRAGMENT,
        "screen_vertex": shaders.SCREEN_VERTEX,
    }


def light_uniforms(lights: Any) -> dict[str, float | tuple[float, ...]]:
    """The light uniforms GLScene sets for a LightsConfig, for other renderers of the GLSL."""
    from .scene import light_uniforms as uniforms

    return uniforms(lights)


def baked_occlusion(parts: tuple[PartTopology, ...], mesh: Mesh, config: ViewConfig) -> list[np.ndarray]:
    """Per-vertex ambient occlusion (N,) float32 per part, as the GL renderers bake it from the
    first frame they draw (`mesh`), for renderers elsewhere that shade with the same GLSL.
    Needs an OpenGL context (EGL): llvmpipe will do, about a second once."""
    import numpy as np

    from . import occlusion
    from .offscreen import Offscreen

    key = occlusion.mesh_key([np.asarray(p.indices) for p in parts], mesh.vertices)
    if occlusion.cached(key) is None:  # drawing the mesh once bakes it (and caches it)
        offscreen = Offscreen(parts, config.model_copy(update={"occlusion": True}))
        try:
            offscreen.render(mesh)
        finally:
            offscreen.release()
    baked = occlusion.cached(key)
    if baked is None:
        raise RuntimeError("the scene did not bake occlusion")
    return [np.asarray(values, np.float32) for values in baked]


def __getattr__(name: str) -> object:
    """`ViewConfig` (camera, lights, background: what every drawing renderer's Config shares),
    for renderers in other plugins, without loading moderngl at plugin load."""
    if name == "ViewConfig":
        from .camera import ViewConfig

        return ViewConfig
    raise AttributeError(name)
