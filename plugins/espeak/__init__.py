"""espeak plugin: the "espeak" synthesizer (libespeak-ng via ctypes) and the `mimika voices` command."""

from __future__ import annotations

from typing import Any

from mimika.pipeline.api import Register, RegisterSynthesizer, hookimpl


@hookimpl
def mimika_synthesizers(register: RegisterSynthesizer) -> None:
    from .synth import EspeakSynthesizer

    register("espeak", EspeakSynthesizer)


@hookimpl
def mimika_phonemizers(register: Register) -> None:
    from .phonemizer import EspeakPhonemizer

    register("espeak", EspeakPhonemizer)


@hookimpl
def mimika_commands(cli: Any) -> None:
    from mimika.pipeline.api import LazyCommand

    cli.add_command(
        LazyCommand(
            "voices",
            "mimika.plugins.espeak.commands:voices",
            "List the espeak voices (the first column is what `voice:` takes).",
        )
    )
