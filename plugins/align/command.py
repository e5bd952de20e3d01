"""`mimika align AUDIO [--text ... | --text-file F] -o BASE`: BASE.jsonl (and BASE.wav) from a
recording, ready for `mimika render --transcript BASE.jsonl`. Every refusal is one line, exit 2,
and nothing is written."""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np

from mimika.pipeline.api import (
    AudioChunk,
    ConfigError,
    MarkedText,
    Transcript,
    atomic_output,
    check_transcript,
    read_optional_text,
    write_recording,
    write_transcript,
)

from .aligner import METHODS, align
from .decode import check_speech, load_audio


def read_text(text: str | None, text_file: Path | None) -> MarkedText | None:
    """The marked text, or None for none; empty or marker-only text is an error."""
    marked = read_optional_text(text, text_file, "--text")
    if marked is not None and not marked.text.strip():
        where = str(text_file) if text_file is not None else "--text"
        raise ConfigError(f"{where}: the text is empty; give the words said, or no text to recognize them")
    return marked


def align_file(
    audio: Path, text: MarkedText | None, language: str, method: str, base: Path
) -> tuple[Path, str]:
    """Align and write; returns the transcript's path and a one-line summary."""
    samples, rate = load_audio(audio)
    check_speech(samples, rate, audio)
    result = align(samples, rate, text, language, method)
    transcript = Transcript(
        events=result.events,
        sample_rate=rate,
        text=text.text if text is not None else result.words,
        alphabet="arpabet" if "sphinx" in result.method else "espeak",
        timing=result.timing,
        duration=len(samples) / rate,
    )
    jsonl = base.with_name(base.name + ".jsonl")
    wav = base.with_name(base.name + ".wav")
    check_transcript(transcript, str(jsonl))
    if wav.resolve() == audio.resolve():  # aligning BASE.wav itself: the transcript names it
        with atomic_output(jsonl) as tmp:
            write_transcript(transcript, tmp, audio_name=wav.name)
    else:
        write_recording(wav, jsonl, [AudioChunk(samples.astype(np.float32), 0, rate)], transcript)
    shown = "" if result.confidence is None else f", confidence {result.confidence:.2f}"
    note = f"; {result.note}" if result.note else ""
    return jsonl, f"{result.timing} by {result.method}{shown}{note}"


@click.command("align")
@click.argument("audio", type=click.Path(path_type=Path))
@click.option("--text", help="What is said (marked text: emotion markers land on their words).")
@click.option("--text-file", type=click.Path(path_type=Path), help="Read the text from a UTF-8 file.")
@click.option(
    "--language", default="en-us", show_default=True, help="An espeak voice or language (uk, de, ...)."
)
@click.option(
    "--method",
    type=click.Choice(METHODS),
    default="auto",
    show_default=True,
    help="auto: PocketSphinx for English, espeak+DTW otherwise.",
)
@click.option(
    "-o",
    "--output",
    "base",
    type=click.Path(path_type=Path),
    required=True,
    help="BASE of BASE.jsonl and BASE.wav.",
)
def align_command(
    audio: Path, text: str | None, text_file: Path | None, language: str, method: str, base: Path
) -> None:
    """Lip sync from a recording (any common format): BASE.jsonl with timed phonemes and words,
    and BASE.wav, the audio it belongs to."""
    marked = read_text(text, text_file)
    if base.suffix.lower() in (".jsonl", ".wav"):
        base = base.with_suffix("")
    if not base.parent.is_dir():
        raise ConfigError(f"-o: folder '{base.parent}' does not exist")
    jsonl, summary = align_file(audio, marked, language, method, base)
    click.echo(f"wrote {jsonl} ({summary})")
