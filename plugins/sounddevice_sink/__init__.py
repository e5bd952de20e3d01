"""The `sounddevice` audio sink (PortAudio). sounddevice itself is imported only when a
stream opens, so this plugin loads on machines without PortAudio."""

from __future__ import annotations

from mimika.pipeline.api import Deferred, RegisterAudioSink, hookimpl

MIMIKA_EXTRA = "live"
"""What its stages need beyond the core install; `mimika plugins` names it where missing."""


@hookimpl
def mimika_audio_sinks(register: RegisterAudioSink) -> None:
    register("sounddevice", Deferred(f"{__name__}.sink:SounddeviceSink"))
