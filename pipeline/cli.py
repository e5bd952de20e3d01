"""The `mimika` command. User mistakes end in one line on stderr and exit 2, never a traceback."""

from __future__ import annotations

import json
import logging
import sys
from pathlib import Path

import click

from .errors import ConfigError, MimikaError, one_line
from .files import read_limited
from .limits import limit
from .live_config import LiveConfig
from .plugins import Registry, call_each_guarded, load_registry, make_plugin_manager
from .profile import Profile, list_profiles, load_profile, read_profile_file, validate_section
from .progress import ProgressBar
from .recording import write_recording
from .runner import build_pipeline, run_offline, synthesize_all
from .signals import Terminated, cleans_up_on_signals
from .text import MarkedText, TextError, parse_marked_text
from .transcript import Transcript

log = logging.getLogger("mimika")

profile_option = click.option(
    "--profile", "-p", default="default", show_default=True, help="Profile name or path."
)
set_option = click.option(
    "--set", "overrides", multiple=True, metavar="SECTION.KEY=VALUE", help="Override a key."
)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("-v", "--verbose", count=True, help="More logging (-vv for debug).")
@click.option("-q", "--quiet", is_flag=True, help="Only errors.")
@click.version_option(package_name="mimika")
@click.pass_context
def cli(ctx: click.Context, verbose: int, quiet: bool) -> None:
    """Text with emotion markers in, a talking NURBS head in sync with the speech out."""
    level = (
        logging.ERROR
        if quiet
        else (logging.INFO, logging.DEBUG)[min(verbose, 1)]
        if verbose
        else logging.WARNING
    )
    logging.basicConfig(level=level, format="mimika: %(message)s", force=True)
    ctx.obj = {"quiet": quiet}


def read_text(text: str | None, text_file: Path | None) -> MarkedText:
    if text is not None and text_file is not None:
        raise ConfigError("give the text or --text-file, not both")
    where = "text"
    if text_file is not None:
        where = str(text_file)
        raw = read_limited(text_file, int(limit("max_text_bytes")), where, "MIMIKA_MAX_TEXT_BYTES")
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ConfigError(f"{text_file}: not UTF-8 text (byte {exc.start})") from None
    if text is None:
        raise ConfigError("nothing to say: give TEXT, --text-file or --transcript")
    try:
        return parse_marked_text(text)
    except TextError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def _yaml_string(value: object) -> str:
    """`value` as a quoted YAML scalar: --set reads values as YAML, where a file named
    `a: b.tsv` is a mapping and `#x.tsv` nothing (a JSON string is valid YAML)."""
    return json.dumps(str(value))


@cli.command()
@click.argument("text", required=False)
@click.option("--text-file", type=click.Path(path_type=Path), help="Read the marked text from a UTF-8 file.")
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
    overrides = list(overrides)
    if transcript is not None:
        if text is not None or text_file is not None:
            raise ConfigError("give TEXT/--text-file or --transcript, not both")
        overrides += ["synthesizer.use=replay", f"synthesizer.transcript={_yaml_string(transcript)}"]
        overrides += ["synthesizer.allow_outside_audio=true"] if allow_outside_audio else []
        overrides += [f"synthesizer.audio={_yaml_string(audio)}"] if audio else []
        overrides += [f"synthesizer.format={_yaml_string(transcript_format)}"] if transcript_format else []
        marked = MarkedText.plain("")
    else:
        if audio is not None:
            raise ConfigError("--audio goes with --transcript")
        marked = read_text(text, text_file)
    registry = load_registry()
    if output is not None:
        renderer = load_profile(profile, registry, overrides, sections=["renderer"]).stages["renderer"]
        if not renderer.factory.writes_file:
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
            from plugins.interop import export_run

            run_transcript = result.transcript(marked.source, pipeline.synthesizer.alphabet)
            export_run(run_transcript, pipeline.mapper.track, export_path, fps, registry)
    finally:
        pipeline.close()
    where = getattr(pipeline.renderer.config, "path", None)
    if not ctx.obj["quiet"]:
        target = f" -> {where}" if where else ""
        click.echo(f"rendered {result.frames} frames, {result.duration:.2f} s of speech{target}", err=True)


@cli.command()
@click.argument("text", required=False)
@click.option("--text-file", type=click.Path(path_type=Path), help="Read the marked text from a UTF-8 file.")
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
    marked = read_text(text, text_file)
    registry = load_registry()
    spec = load_profile(profile, registry, overrides, sections=["synthesizer"]).stages["synthesizer"]
    base = Path(base)
    if base.suffix in (".jsonl", ".wav"):
        base = base.with_suffix("")
    if not base.parent.is_dir():
        raise ConfigError(f"-o {base}: folder {base.parent} does not exist")
    from .stages import BuildContext

    synthesizer = spec.factory(spec.config, BuildContext(registry=registry))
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


@cli.command()
@click.option(
    "--options",
    "options_of",
    is_flag=False,
    flag_value="",
    default=None,
    metavar="[NAME]",
    help="Print each stage's options (or only stage NAME's) with types, defaults and docs.",
)
def plugins(options_of):
    """Each plugin, where it came from, and what it registers."""
    registry = load_registry()
    if options_of is not None:
        from .options import describe_stages

        lines = list(describe_stages(registry, options_of or None))
        if not lines:
            raise ConfigError(f"--options: no stage named '{options_of}'")
        click.echo("\n".join(lines))
        return
    provided: dict[str, list[str]] = {}
    for kind, items in registry.items.items():
        for name, registration in items.items():
            provided.setdefault(registration.plugin, []).append(f"{kind} {name}")
    for info in sorted(registry.plugins, key=lambda p: p.name):
        status = (
            f"FAILED: {info.error}" if info.error else ", ".join(sorted(provided.get(info.name, []))) or "-"
        )
        click.echo(f"{info.name:<12} {info.source:<16} {info.module:<28} {status}")


@cli.command()
def profiles():
    """The profiles found by name (profiles/ and MIMIKA_PROFILE_PATH)."""
    for name, path in list_profiles().items():
        description = read_profile_file(path).get("description", "")
        click.echo(f"{name:<20} {description}")


@cli.command()
@click.argument("profile")
@set_option
def check(profile, overrides):
    """Validate PROFILE (name or path) against the installed plugins."""
    registry = load_registry()
    loaded = load_profile(profile, registry, overrides)
    check_live_sections(loaded, registry)
    chosen = ", ".join(f"{section} {spec.use}" for section, spec in loaded.stages.items())
    click.echo(f"{loaded.path}: ok ({chosen})")


def check_live_sections(loaded: Profile, registry: Registry) -> None:
    """What serve and chat check beyond the stages, checked the same way: the live driver's
    `live:` section and the `responder:` (built, as serve builds it, then closed)."""
    validate_section(LiveConfig, loaded.section("live"), f"{loaded.origin('live')}: live")
    if loaded.section("responder"):
        from plugins.assistant.commands import make_responder

        responder = make_responder(registry, None, None, None, None, (), loaded)
        if responder is not None:
            responder.close()


def _add_plugin_commands() -> None:
    try:
        pm, _ = make_plugin_manager()
        call_each_guarded(pm, "mimika_commands", cli=cli)
    except MimikaError as exc:
        click.echo(f"mimika: error: {one_line(str(exc))}", err=True)
        sys.exit(exc.exit_code)
    try:
        from .live_cli import say
    except ImportError:
        return
    cli.add_command(say)


def main() -> None:
    _add_plugin_commands()
    try:
        cli.main(standalone_mode=False)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)
    except click.ClickException as exc:
        exc.show()
        sys.exit(exc.exit_code)
    except click.exceptions.Abort:  # click's name for Ctrl-C (and EOF at a prompt)
        click.echo("mimika: interrupted", err=True)
        sys.exit(130)
    except MimikaError as exc:
        click.echo(f"mimika: error: {one_line(str(exc))}", err=True)
        sys.exit(exc.exit_code)
    except KeyboardInterrupt:
        click.echo("mimika: interrupted", err=True)
        sys.exit(130)
    except Terminated as exc:
        click.echo(f"mimika: {exc}", err=True)
        sys.exit(exc.exit_code)
