"""piper plugin: the "piper" synthesizer, a neural voice (VITS on onnxruntime) with exact timing."""

from __future__ import annotations

from mimika.pipeline.api import Deferred, RegisterSynthesizer, hookimpl

MIMIKA_EXTRA = "piper"
"""What its stages need beyond the core install; `mimika plugins` names it where missing."""


@hookimpl
def mimika_synthesizers(register: RegisterSynthesizer) -> None:
    register("piper", Deferred(f"{__name__}.synth:PiperSynthesizer"))
