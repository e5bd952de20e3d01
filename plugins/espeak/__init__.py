"""espeak plugin: the "espeak" synthesizer (libespeak-ng via ctypes) and the `mimika voices` command."""

from __future__ import annotations

from typing import Any

from mimika.pipeline.hookspecs import RegisterSynthesizer, hookimpl
from mimika.pipeline.plugins import lazy_attributes

__all__ = ["EspeakSynthesizer", "binding", "check_not_consuming", "coerce_text"]

# The public face other plugins use (a reference voice, espeak's phonemes, its text rules).
__getattr__ = lazy_attributes(
    __name__,
    {"EspeakSynthesizer": ".synth", "check_not_consuming": ".synth", "coerce_text": ".synth"},
)


@hookimpl
def mimika_synthesizers(register: RegisterSynthesizer) -> None:
    from .synth import EspeakSynthesizer

    register("espeak", EspeakSynthesizer)


@hookimpl
def mimika_commands(cli: Any) -> None:
    from mimika.pipeline.cli.lazy import LazyCommand

    cli.add_command(
        LazyCommand(
            "voices",
            "mimika.plugins.espeak.commands:voices",
            "List the espeak voices (the first column is what `voice:` takes).",
        )
    )
