"""`mimika export`: turn a transcription from one format into another, or into channel weights."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import click

from mimika.pipeline.api import ConfigError, Transcript, check_output_file, check_regular_file

MAX_FPS = 1000.0
"""As for a renderer's fps: a CSV row per frame, so 1e9 would write for ever."""


def with_audio(transcript: Transcript, audio: Path) -> Transcript:
    """The transcription with its WAV (checked), whose rate and length it then states."""
    from mimika.pipeline.api import read_wav

    samples, rate = read_wav(audio)
    duration = max(len(samples) / rate, transcript.end_time())
    return dataclasses.replace(transcript, audio_path=audio.resolve(), sample_rate=rate, duration=duration)


@click.command("export")
@click.option("--transcript", "source", required=True, type=click.Path(path_type=Path),
              help="Transcription to read (Rhubarb, Polly, Azure, TextGrid, .pho, .jsonl).")  # fmt: skip
@click.option("-o", "--output", required=True, type=click.Path(path_type=Path),
              help="Written by extension: .json (Rhubarb), .tsv, .jsonl, .csv ...")  # fmt: skip
@click.option("--format", "source_format", help="Format of --transcript, when its extension does not tell.")
@click.option("--to", "target_format", help="Format to write, when the output's extension does not tell.")
@click.option(
    "--audio", type=click.Path(path_type=Path), help="WAV the transcription goes with (kept in .jsonl)."
)
@click.option("--fps", type=float, default=30.0, show_default=True, help="Frame rate of a .csv export.")
def export_command(source: Path, output: Path, source_format: str | None, target_format: str | None,
                   audio: Path | None, fps: float) -> None:  # fmt: skip
    """Read a transcription and write it as OUTPUT's format says."""
    from mimika.pipeline.api import load_registry, load_transcript

    from .export import export_run, transcript_formats

    check_regular_file(source, "--transcript")
    if audio is not None:
        check_regular_file(audio, "--audio")
    check_output_file(output, f"-o {output}")
    if not 1.0 <= fps <= MAX_FPS:  # also false for NaN
        raise ConfigError(f"--fps must be between 1 and {MAX_FPS:g}, got {fps:g}")
    registry = load_registry()
    formats = transcript_formats(registry)
    transcript = load_transcript(source, formats, source_format)
    if audio is not None:
        transcript = with_audio(transcript, audio)
    export_run(transcript, None, output, fps, registry, format_name=target_format)
    click.echo(f"wrote {output} ({len(transcript.events)} events, {transcript.end_time():.2f} s)", err=True)
