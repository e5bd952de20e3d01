"""The `sounddevice` audio sink (PortAudio). sounddevice itself is imported only when a
stream opens, so this plugin loads on machines without PortAudio."""

from pipeline.hookspecs import hookimpl

from .sink import SounddeviceSink


@hookimpl
def mimika_audio_sinks(register):
    register("sounddevice", SounddeviceSink)
