"""Interop: read the lip-sync and alignment files other programs write (Rhubarb Lip Sync,
Amazon Polly speech marks, Azure viseme events, Praat TextGrid, MBROLA .pho), drive the
face from ARKit curves (Live Link Face CSV, MediaPipe blendshapes: the arkit-curves mapper), and
export a run as Rhubarb JSON/TSV/XML, those formats, or per-frame channel weights (CSV).
See docs/interop.md."""

from __future__ import annotations

from typing import Any

from mimika.pipeline.api import (
    RegisterExporter,
    RegisterMapper,
    RegisterTranscriptFormat,
    hookimpl,
    lazy_attributes,
)

__all__ = ["builtin_formats", "export_run", "transcript_formats", "write_channel_csv"]


@hookimpl
def mimika_transcript_formats(register: RegisterTranscriptFormat) -> None:
    from .formats import builtin_formats

    for name, fmt in builtin_formats().items():
        register(name, fmt)


@hookimpl
def mimika_mappers(register: RegisterMapper) -> None:
    from .curves_mapper import ArkitCurvesMapper

    register("arkit-curves", ArkitCurvesMapper)


@hookimpl
def mimika_exporters(register: RegisterExporter) -> None:
    from .export import export_run

    register("lipsync", export_run)


@hookimpl
def mimika_commands(cli: Any) -> None:
    from mimika.pipeline.api import LazyCommand

    cli.add_command(
        LazyCommand(
            "export",
            "mimika.plugins.interop.cli:export_command",
            "Read a transcription and write it as OUTPUT's format says.",
        )
    )


__getattr__ = lazy_attributes(
    __name__,
    {
        "builtin_formats": ".formats",
        "export_run": ".export",
        "transcript_formats": ".export",
        "write_channel_csv": ".csv_export",
    },
)
