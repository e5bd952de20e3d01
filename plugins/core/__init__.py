"""The framework's own stages: `null` renderer, `null` and `wav` sinks, `replay` synthesizer,
and the project's transcript format. Each hook imports its stage, so loading the plugin
(as `mimika --help` does) stays cheap."""

from __future__ import annotations

from mimika.pipeline.api import (
    RegisterAudioSink,
    RegisterRenderer,
    RegisterSynthesizer,
    RegisterTranscriptFormat,
    hookimpl,
)


@hookimpl
def mimika_synthesizers(register: RegisterSynthesizer) -> None:
    from .replay import ReplaySynthesizer

    register("replay", ReplaySynthesizer)


@hookimpl
def mimika_renderers(register: RegisterRenderer) -> None:
    from .null_renderer import NullRenderer

    register("null", NullRenderer)


@hookimpl
def mimika_audio_sinks(register: RegisterAudioSink) -> None:
    from .sinks import NullSink, WavSink

    register("null", NullSink)
    register("wav", WavSink)


@hookimpl
def mimika_transcript_formats(register: RegisterTranscriptFormat) -> None:
    from mimika.pipeline.api import MimikaFormat

    register("mimika", MimikaFormat())
