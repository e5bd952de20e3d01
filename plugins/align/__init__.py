"""align: lip sync from any recording. `mimika align AUDIO [--text ...] -o BASE` writes a
transcript of the recording (espeak + DTW forced alignment for any espeak voice, PocketSphinx
for English, and PocketSphinx's phone decoder when there is no text), and the `recording`
synthesizer, which speaks a recording with those events."""

from __future__ import annotations

from typing import Any

from pipeline.hookspecs import Register, hookimpl


@hookimpl
def mimika_synthesizers(register: Register) -> None:
    from .recording import RecordingSynthesizer

    register("recording", RecordingSynthesizer)


@hookimpl
def mimika_commands(cli: Any) -> None:
    from .command import add_commands

    add_commands(cli)
