"""The offline commands: `render` (text or a transcription to video) and `record`."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import click

from ..errors import ConfigError
from ..files import check_output_file, check_regular_file
from ..signals import cleans_up_on_signals
from ..text import MarkedText
from .inputs import profile_option, read_text, set_option, text_file_option, yaml_string

if TYPE_CHECKING:  # the stages load with the command, not with `mimika --help`
    from ..stages import Renderer, Synthesizer


@click.command()
@click.argument("text", required=False)
@text_file_option
@click.option(
    "--transcript", type=click.Path(path_type=Path), help="Render a recorded or imported transcription."
)
@click.option("--audio", type=click.Path(path_type=Path), help="WAV to play with --transcript.")
@click.option("--format", "transcript_format", help="Transcript format, when the extension does not tell.")
@click.option("-o", "--output", type=click.Path(path_type=Path), help="Output file (sets renderer.path).")
@click.option("--export", "export_path", type=click.Path(path_type=Path), help="Also export the lip sync.")
@click.option(
    "--allow-outside-audio",
    is_flag=True,
    help="Play a WAV the transcript names outside its own folder (refused by default).",
)
@profile_option
@set_option
@click.pass_context
@cleans_up_on_signals
def render(
    ctx,
    text,
    text_file,
    transcript,
    audio,
    transcript_format,
    output,
    export_path,
    allow_outside_audio,
    profile,
    overrides,
):
    """Render TEXT (or a transcription) to a video, frames, or nothing, as the profile says."""
    from ..plugins import command_registry
    from ..profile import load_profile
    from ..progress import ProgressBar
    from ..runner import build_pipeline, run_offline

    overrides = list(overrides)
    if export_path is not None:  # checked now, as the renderer checks -o, not after the render
        check_output_file(export_path, f"--export {export_path}")
    if transcript is not None:
        if text is not None or text_file is not None:
            raise ConfigError("give TEXT/--text-file or --transcript, not both")
        check_regular_file(transcript, "--transcript")
        if audio is not None:
            check_regular_file(audio, "--audio")
        overrides += ["synthesizer.use=replay", f"synthesizer.transcript={yaml_string(transcript)}"]
        overrides += ["synthesizer.allow_outside_audio=true"] if allow_outside_audio else []
        overrides += [f"synthesizer.audio={yaml_string(audio)}"] if audio else []
        overrides += [f"synthesizer.format={yaml_string(transcript_format)}"] if transcript_format else []
        marked = MarkedText.plain("")
    else:
        if audio is not None:
            raise ConfigError("--audio goes with --transcript")
        marked = read_text(text, text_file)
    registry = command_registry()
    if output is not None:
        renderer = load_profile(profile, registry, overrides, sections=["renderer"]).stages["renderer"]
        # the renderer section's factory was registered through mimika_renderers
        if not cast("type[Renderer[Any]]", renderer.factory).writes_file:
            raise ConfigError(
                f"renderer '{renderer.use}' writes no file; drop -o or pick a renderer with a path"
            )
        overrides.append(f"renderer.path={output}")
    pipeline = build_pipeline(profile, overrides, registry)
    try:
        fps = float(getattr(pipeline.renderer.config, "fps", 30.0))
        progress = None if ctx.obj["quiet"] else ProgressBar(fps)
        result = run_offline(pipeline, marked, progress)
        if export_path is not None:
            export = registry.get("exporter", "lipsync").factory
            run_transcript = result.transcript(marked.source, pipeline.synthesizer.alphabet)
            export(run_transcript, pipeline.mapper.track, export_path, fps, registry)
    finally:
        pipeline.close()
    where = getattr(pipeline.renderer.config, "path", None)
    if not ctx.obj["quiet"]:
        target = f" -> {where}" if where else ""
        click.echo(f"rendered {result.frames} frames, {result.duration:.2f} s of speech{target}", err=True)


@click.command()
@click.argument("text", required=False)
@text_file_option
@click.option(
    "-o",
    "--output",
    "base",
    required=True,
    type=click.Path(path_type=Path),
    help="Writes BASE.jsonl, BASE.wav.",
)
@profile_option
@set_option
@cleans_up_on_signals
def record(text, text_file, base, profile, overrides):
    """Synthesize TEXT and keep it as a transcription (BASE.jsonl beside BASE.wav)."""
    from ..plugins import command_registry
    from ..profile import load_profile
    from ..recording import write_recording
    from ..runner import synthesize_all
    from ..stages import BuildContext
    from ..transcript import Transcript

    marked = read_text(text, text_file)
    registry = command_registry()
    spec = load_profile(profile, registry, overrides, sections=["synthesizer"]).stages["synthesizer"]
    base = Path(base)
    if base.suffix in (".jsonl", ".wav"):
        base = base.with_suffix("")
    if not base.parent.is_dir():
        raise ConfigError(f"-o {base}: folder {base.parent} does not exist")
    # the synthesizer section's factory was registered through mimika_synthesizers
    synthesizer = cast("Synthesizer[Any]", spec.factory(spec.config, BuildContext(registry=registry)))
    try:
        chunks, events = synthesize_all(synthesizer, marked)
    finally:
        synthesizer.close()
    if not chunks:
        raise ConfigError("the synthesizer produced no audio for this text")
    wav_path, jsonl_path = base.with_suffix(".wav"), base.with_suffix(".jsonl")
    duration = max(c.end_sample for c in chunks) / chunks[0].sample_rate
    transcript = Transcript(
        events=tuple(events),
        sample_rate=chunks[0].sample_rate,
        text=marked.source,
        alphabet=synthesizer.alphabet,
        timing=synthesizer.timing,
        duration=duration,
    )
    write_recording(wav_path, jsonl_path, chunks, transcript)
    click.echo(f"wrote {jsonl_path} ({len(events)} events) and {wav_path} ({duration:.2f} s)", err=True)
