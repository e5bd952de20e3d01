"""pyttsx3 plugin: the "pyttsx3" synthesizer (SAPI5, NSSS, espeak through pyttsx3), estimated timing."""

from __future__ import annotations

from mimika.pipeline.api import RegisterSynthesizer, hookimpl

MIMIKA_EXTRA = "pyttsx3"
"""What its stages need beyond the core install; `mimika plugins` names it where missing."""


@hookimpl
def mimika_synthesizers(register: RegisterSynthesizer) -> None:
    from .synth import Pyttsx3Synthesizer

    register("pyttsx3", Pyttsx3Synthesizer)
