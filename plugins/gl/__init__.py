"""OpenGL renderers: snapshot (PNG), frames (numbered PNGs), video (MP4/WebM), window (live)."""

from __future__ import annotations

from pipeline.hookspecs import Register, hookimpl


@hookimpl
def mimika_renderers(register: Register) -> None:
    from .snapshot import SnapshotRenderer

    register("snapshot", SnapshotRenderer)
