"""The `pulse` audio sink: a native PulseAudio stream (libpulse through ctypes), loaded on
machines without libpulse too; the library is opened only when a stream opens."""

from __future__ import annotations

from mimika.pipeline.api import Deferred, RegisterAudioSink, hookimpl


@hookimpl
def mimika_audio_sinks(register: RegisterAudioSink) -> None:
    register("pulse", Deferred(f"{__name__}.sink:PulseSink"))
