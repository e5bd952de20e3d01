"""align: lip sync from any recording. `mimika align AUDIO [--text ...] -o BASE` writes a
transcript of the recording (espeak + DTW forced alignment for any espeak voice, PocketSphinx
for English, and PocketSphinx's phone decoder when there is no text), and the `recording`
synthesizer, which speaks a recording with those events."""

from __future__ import annotations

from typing import Any

from mimika.pipeline.hookspecs import Register, hookimpl
from mimika.pipeline.plugins import lazy_attributes

__all__ = ["align_espeak"]

# The public face: other plugins (pyttsx3's `timing: aligned`) align their own audio with it.
__getattr__ = lazy_attributes(__name__, {"align_espeak": ".espeak_dtw"})


MIMIKA_EXTRA = "align"
"""What its stages need beyond the core install; `mimika plugins` names it where missing."""


@hookimpl
def mimika_synthesizers(register: Register) -> None:
    from .recording import RecordingSynthesizer

    register("recording", RecordingSynthesizer)


@hookimpl
def mimika_commands(cli: Any) -> None:
    from mimika.pipeline.cli.lazy import LazyCommand

    cli.add_command(
        LazyCommand(
            "align",
            "mimika.plugins.align.command:align_command",
            "Lip sync from a recording (any common format): BASE.jsonl with timed phonemes and words, and BASE.wav, the audio it belongs to.",
        )
    )
