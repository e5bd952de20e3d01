"""espeak plugin: the "espeak" synthesizer (libespeak-ng via ctypes) and the `mimika voices` command."""

from __future__ import annotations

from typing import Any

from mimika.pipeline.api import Deferred, Register, RegisterSynthesizer, hookimpl


@hookimpl
def mimika_synthesizers(register: RegisterSynthesizer) -> None:
    register("espeak", Deferred(f"{__name__}.synth:EspeakSynthesizer"))


@hookimpl
def mimika_phonemizers(register: Register) -> None:
    register("espeak", Deferred(f"{__name__}.phonemizer:EspeakPhonemizer"))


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
