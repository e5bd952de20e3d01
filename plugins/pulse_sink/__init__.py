"""The `pulse` audio sink: a native PulseAudio stream (libpulse through ctypes), loaded on
machines without libpulse too; the library is opened only when a stream opens."""

from pipeline.hookspecs import hookimpl


@hookimpl
def mimika_audio_sinks(register):
    from .sink import PulseSink

    register("pulse", PulseSink)
