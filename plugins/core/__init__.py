"""The framework's own stages: `null` renderer, `null` and `wav` sinks, `replay` synthesizer,
and the project's transcript format."""

from pipeline.hookspecs import hookimpl
from pipeline.transcript import MimikaFormat

from .null_renderer import NullRenderer
from .replay import ReplaySynthesizer
from .sinks import NullSink, WavSink


@hookimpl
def mimika_synthesizers(register):
    register("replay", ReplaySynthesizer)


@hookimpl
def mimika_renderers(register):
    register("null", NullRenderer)


@hookimpl
def mimika_audio_sinks(register):
    register("null", NullSink)
    register("wav", WavSink)


@hookimpl
def mimika_transcript_formats(register):
    register("mimika", MimikaFormat())
