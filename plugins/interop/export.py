"""Export a run (or any transcription) by the output file's extension.

.json Rhubarb JSON, .tsv Rhubarb TSV, .xml Rhubarb XML, .jsonl the project's own
format, .csv per-frame channel weights; any other writable transcript format
registered by a plugin is found by its extension too (.TextGrid, .pho, .marks,
.azure.json ...). The longest matching extension wins, so `x.azure.json` is
Azure, not Rhubarb.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from mimika.pipeline.api import (
    ConfigError,
    FaceTrack,
    MimikaFormat,
    Transcript,
    TranscriptFormat,
    check_output_file,
    pick_writer,
)

from .csv_export import write_channel_csv
from .formats import builtin_formats

if TYPE_CHECKING:
    from mimika.pipeline.api import Registry


def transcript_formats(registry: Registry | None) -> dict[str, TranscriptFormat]:
    """Every registered format, or (no registry) this plugin's and the project's own."""
    if registry is not None:
        found = {name: reg.factory for name, reg in registry.items["transcript_format"].items()}
        if found:
            return found
    return {"mimika": MimikaFormat(), **builtin_formats()}


def map_transcript(transcript: Transcript, registry: Registry | None) -> FaceTrack:
    """The FaceTrack the "visemes" mapper makes of the transcription's events."""
    if registry is None:
        from mimika.pipeline.api import load_registry

        registry = load_registry()
    from mimika.pipeline.api import BuildContext

    factory = registry.get("mapper", "visemes").factory
    mapper = factory(None, BuildContext(registry=registry))
    try:
        return mapper.map(transcript.events, transcript.end_time())
    finally:
        mapper.close()


def export_run(
    transcript: Transcript,
    track: FaceTrack | None,
    path: Path,
    fps: float,
    registry: Registry | None,
    format_name: str | None = None,
) -> None:
    """Write `transcript` (and, for .csv, `track`, or the visemes mapper's track) to `path`;
    a failed write (a full disk, a folder that refuses files) is a one-line error, not a traceback."""
    path = Path(path)
    check_output_file(path, str(path))
    try:
        if format_name in (None, "csv") and (format_name == "csv" or path.suffix.lower() == ".csv"):
            if track is None:
                track = map_transcript(transcript, registry)
            write_channel_csv(track, path, fps, transcript.end_time())
            return
        pick_writer(path, transcript_formats(registry), format_name).write(transcript, path)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot write ({exc.strerror or exc})") from None
