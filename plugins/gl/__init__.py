"""OpenGL renderers: snapshot (PNG), frames (numbered PNGs), video (MP4/WebM), window (live)."""

from __future__ import annotations

from mimika.pipeline.api import Deferred, Register, hookimpl


@hookimpl
def mimika_renderers(register: Register) -> None:
    register("snapshot", Deferred(f"{__name__}.snapshot:SnapshotRenderer"))
    register("video", Deferred(f"{__name__}.video:VideoRenderer"))
    register("frames", Deferred(f"{__name__}.frames:FramesRenderer"))
    register("window", Deferred(f"{__name__}.window:WindowRenderer"))


@hookimpl
def mimika_shadings(register: Register) -> None:
    """Its GLSL, light uniforms and occlusion bake, for renderers elsewhere that shade the head
    the same way (the web page)."""
    register("glsl", Deferred(f"{__name__}.shading:GlslShading"))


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
