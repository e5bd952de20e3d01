"""align: lip sync from any recording. `mimika align AUDIO [--text ...] -o BASE` writes a
transcript of the recording (espeak + DTW forced alignment for any espeak voice, PocketSphinx
for English, and PocketSphinx's phone decoder when there is no text)."""

from __future__ import annotations

from typing import Any

from pipeline.hookspecs import hookimpl


@hookimpl
def mimika_commands(cli: Any) -> None:
    from .command import add_commands

    add_commands(cli)
