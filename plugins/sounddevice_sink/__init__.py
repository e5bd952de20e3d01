"""The `sounddevice` audio sink (PortAudio). sounddevice itself is imported only when a
stream opens, so this plugin loads on machines without PortAudio."""

from __future__ import annotations

from mimika.pipeline.hookspecs import RegisterAudioSink, hookimpl


@hookimpl
def mimika_audio_sinks(register: RegisterAudioSink) -> None:
    from .sink import SounddeviceSink

    register("sounddevice", SounddeviceSink)
