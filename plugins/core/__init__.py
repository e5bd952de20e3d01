"""The framework's own stages: `null` renderer, `null` and `wav` sinks, `replay` synthesizer,
and the project's transcript format. Each hook registers its stage by name (`Deferred`), so
loading the plugin (as every command does) imports none of them."""

from __future__ import annotations

from mimika.pipeline.api import (
    Deferred,
    RegisterAudioSink,
    RegisterRenderer,
    RegisterSynthesizer,
    RegisterTranscriptFormat,
    hookimpl,
)


@hookimpl
def mimika_synthesizers(register: RegisterSynthesizer) -> None:
    register("replay", Deferred(f"{__name__}.replay:ReplaySynthesizer"))


@hookimpl
def mimika_renderers(register: RegisterRenderer) -> None:
    register("null", Deferred(f"{__name__}.null_renderer:NullRenderer"))


@hookimpl
def mimika_audio_sinks(register: RegisterAudioSink) -> None:
    register("null", Deferred(f"{__name__}.sinks:NullSink"))
    register("wav", Deferred(f"{__name__}.sinks:WavSink"))


@hookimpl
def mimika_transcript_formats(register: RegisterTranscriptFormat) -> None:
    from mimika.pipeline.api import MimikaFormat

    register("mimika", MimikaFormat())
