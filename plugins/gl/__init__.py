"""OpenGL renderers: snapshot (PNG), frames (numbered PNGs), video (MP4/WebM), window (live)."""

from __future__ import annotations

from mimika.pipeline.api import Register, hookimpl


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
def mimika_shadings(register: Register) -> None:
    """Its GLSL, light uniforms and occlusion bake, for renderers elsewhere that shade the head
    the same way (the web page)."""
    from .shading import GlslShading

    register("glsl", GlslShading)


@hookimpl
def mimika_commands(cli) -> None:
    from mimika.pipeline.api import LazyCommand

    cli.add_command(
        LazyCommand(
            "snapshot",
            "mimika.plugins.gl.commands:snapshot",
            "Contact sheet PNG: neutral front and 3/4, every viseme, every emotion at 100%, labelled.",
        )
    )
