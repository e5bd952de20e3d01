"""web plugin: the face in a web page (`mimika serve --web`, docs/web.md).

The `web` renderer sends the pose's numbers each frame and the `web` audio sink the
audio; the page (static/, plain WebGL2 and an AudioWorklet) gets the head model once
and tessellates it on the browser's GPU with the GL renderer's shaders. `WebSide` is
what the server builds to serve the page and its viewers.
"""

from __future__ import annotations

from mimika.pipeline.api import Deferred, Register, hookimpl

MIMIKA_EXTRA = "web"
"""What its stages need beyond the core install; `mimika plugins` names it where missing."""


@hookimpl
def mimika_renderers(register: Register) -> None:
    register("web", Deferred(f"{__name__}.renderer:WebRenderer"))


@hookimpl
def mimika_audio_sinks(register: Register) -> None:
    register("web", Deferred(f"{__name__}.sink:WebSink"))


@hookimpl
def mimika_pages(register: Register) -> None:
    """The page and its viewers, for `mimika serve --web` (plugins/assistant's server)."""
    register("web", open_page)


def open_page(assistant: object, loopback_only: bool) -> object:
    """The WebSide of `assistant`'s server; websockets loads only here, when it is served."""
    from .glue import WebSide

    return WebSide(assistant, loopback_only=loopback_only)
