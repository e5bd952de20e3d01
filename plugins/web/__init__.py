"""web plugin: the face in a web page (`mimika serve --web`, docs/web.md).

The `web` renderer sends the pose's numbers each frame and the `web` audio sink the
audio; the page (static/, plain WebGL2 and an AudioWorklet) gets the head model once
and tessellates it on the browser's GPU with the GL renderer's shaders. `WebSide` is
what the server builds to serve the page and its viewers.
"""

from __future__ import annotations

from typing import Any

from mimika.pipeline.hookspecs import Register, hookimpl

MIMIKA_EXTRA = "web"
"""What its stages need beyond the core install; `mimika plugins` names it where missing."""


@hookimpl
def mimika_renderers(register: Register) -> None:
    from .renderer import WebRenderer

    register("web", WebRenderer)


@hookimpl
def mimika_audio_sinks(register: Register) -> None:
    from .sink import WebSink

    register("web", WebSink)


def __getattr__(name: str) -> Any:
    """`WebSide` (the server's page and viewers) and `export_model`, loaded when used."""
    if name == "WebSide":
        from .glue import WebSide

        return WebSide
    if name == "export_model":
        from .export import export_model

        return export_model
    raise AttributeError(name)
