"""pyttsx3 plugin: the "pyttsx3" synthesizer (SAPI5, NSSS, espeak through pyttsx3), estimated timing."""

from __future__ import annotations

from pipeline.hookspecs import Register, hookimpl


@hookimpl
def mimika_synthesizers(register: Register) -> None:
    from .synth import Pyttsx3Synthesizer

    register("pyttsx3", Pyttsx3Synthesizer)
