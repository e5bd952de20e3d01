"""The `sounddevice` audio sink (PortAudio). sounddevice itself is imported only when a
stream opens, so this plugin loads on machines without PortAudio."""

from pipeline.hookspecs import hookimpl


@hookimpl
def mimika_audio_sinks(register):
    from .sink import SounddeviceSink

    register("sounddevice", SounddeviceSink)
