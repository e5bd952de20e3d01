"""Viseme and emotion mapper: timed phonemes and emotion events in, a FaceTrack out.

`sets` holds the viseme sets and phoneme tables (used by the interop formats too).
"""

from __future__ import annotations

from mimika.pipeline.api import Deferred, RegisterMapper, hookimpl


@hookimpl
def mimika_mappers(register: RegisterMapper) -> None:
    register("visemes", Deferred(f"{__name__}.mapper:VisemeMapper"))
