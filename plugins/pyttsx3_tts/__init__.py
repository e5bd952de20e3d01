"""pyttsx3 plugin: the "pyttsx3" synthesizer (SAPI5, NSSS, espeak through pyttsx3), estimated timing."""

from __future__ import annotations

from mimika.pipeline.api import Deferred, RegisterSynthesizer, hookimpl

MIMIKA_EXTRA = "pyttsx3"
"""What its stages need beyond the core install; `mimika plugins` names it where missing."""


@hookimpl
def mimika_synthesizers(register: RegisterSynthesizer) -> None:
    register("pyttsx3", Deferred(f"{__name__}.synth:Pyttsx3Synthesizer"))
