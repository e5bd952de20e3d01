"""`mimika voices`: what espeak can speak, so a profile's `voice:` can be chosen."""

from __future__ import annotations

import click

from mimika.pipeline.api import ConfigError

from . import binding


def voice_table(language: str | None = None, library: str | None = None) -> list[str]:
    """One line per voice: the name to put in a profile, its languages, gender and espeak name."""
    engine = binding.engine(library)
    with binding.LOCK:
        voices = engine.voices()
    wanted = language.lower() if language else None
    lines = []
    for voice in sorted(voices, key=lambda v: (v.languages[:1], v.identifier)):
        if wanted and not any(lang.lower().startswith(wanted) for lang in voice.languages):
            continue
        use = voice.languages[0] if voice.languages else voice.identifier
        others = ", ".join(voice.languages[1:])
        line = f"{use:<14} {voice.identifier:<22} {voice.gender or '-':<7} {voice.name}"
        lines.append(line + (f"  (also: {others})" if others else ""))
    if wanted and not lines:
        raise ConfigError(f"espeak has no voice for language '{language}'")
    return lines


@click.command("voices")
@click.option("--language", "-l", default=None, help="Only languages starting with this (en, uk ...).")
@click.option("--library", default=None, help="Another libespeak-ng to ask (default: espeakng-loader's).")
def voices(language: str | None, library: str | None) -> None:
    """List the espeak voices (the first column is what `voice:` takes)."""
    try:
        lines = voice_table(language, library)
    except ConfigError as exc:
        raise click.ClickException(str(exc)) from None
    click.echo(f"{'voice':<14} {'identifier':<22} {'gender':<7} name")
    for line in lines:
        click.echo(line)
