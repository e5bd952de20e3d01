"""align: lip sync from any recording. `mimika align AUDIO [--text ...] -o BASE` writes a
transcript of the recording (espeak + DTW forced alignment for any espeak voice, PocketSphinx
for English, and PocketSphinx's phone decoder when there is no text), and the `recording`
synthesizer, which speaks a recording with those events."""

from __future__ import annotations

from typing import Any

from mimika.pipeline.api import Deferred, Register, hookimpl

MIMIKA_EXTRA = "align"
"""What its stages need beyond the core install; `mimika plugins` names it where missing."""


@hookimpl
def mimika_synthesizers(register: Register) -> None:
    register("recording", Deferred(f"{__name__}.recording:RecordingSynthesizer"))


@hookimpl
def mimika_aligners(register: Register) -> None:
    """espeak + DTW, for any espeak voice: pyttsx3's `timing: aligned` aligns its own audio so."""
    register("espeak-dtw", Deferred(f"{__name__}.espeak_dtw:align_espeak"))


@hookimpl
def mimika_commands(cli: Any) -> None:
    from mimika.pipeline.api import LazyCommand

    cli.add_command(
        LazyCommand(
            "align",
            "mimika.plugins.align.command:align_command",
            "Lip sync from a recording (any common format): BASE.jsonl with timed phonemes and words, and BASE.wav, the audio it belongs to.",
        )
    )
