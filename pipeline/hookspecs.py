"""Build-time hooks. Each takes a `register` callback, as simonw/llm's do; none runs per frame."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pluggy

hookspec = pluggy.HookspecMarker("mimika")
hookimpl = pluggy.HookimplMarker("mimika")

Register = Callable[[str, Any], None]


@hookspec
def mimika_synthesizers(register: Register) -> None:
    """register("espeak", EspeakSynthesizer): a Synthesizer subclass."""


@hookspec
def mimika_mappers(register: Register) -> None:
    """register("visemes", VisemeMapper): a Mapper subclass."""


@hookspec
def mimika_animators(register: Register) -> None:
    """register("nurbs", NurbsAnimator): an Animator subclass."""


@hookspec
def mimika_renderers(register: Register) -> None:
    """register("video", VideoRenderer): a Renderer subclass."""


@hookspec
def mimika_audio_sinks(register: Register) -> None:
    """register("wav", WavSink): an AudioSink subclass."""


@hookspec
def mimika_transcript_formats(register: Register) -> None:
    """register("rhubarb-json", TranscriptFormat(...)): readers and writers of transcriptions."""


@hookspec
def mimika_face_models(register: Register) -> None:
    """register("head", path_or_loader): a head model the nurbs animator can load by name."""


@hookspec
def mimika_responders(register: Register) -> None:
    """register("echo", EchoResponder): what the assistant answers a user's line with."""


@hookspec
def mimika_commands(cli: Any) -> None:
    """Add click commands to the `mimika` group."""
