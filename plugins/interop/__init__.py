"""Interop: read the lip-sync and alignment files other programs write (Rhubarb Lip Sync,
Amazon Polly speech marks, Azure viseme events, Praat TextGrid, MBROLA .pho), and
export a run as Rhubarb JSON/TSV/XML, those formats, or per-frame channel weights (CSV).
See docs/interop.md."""

from __future__ import annotations

from typing import Any

from pipeline.hookspecs import RegisterExporter, RegisterTranscriptFormat, hookimpl

__all__ = ["builtin_formats", "export_run", "write_channel_csv"]


@hookimpl
def mimika_transcript_formats(register: RegisterTranscriptFormat) -> None:
    from .formats import builtin_formats

    for name, fmt in builtin_formats().items():
        register(name, fmt)


@hookimpl
def mimika_exporters(register: RegisterExporter) -> None:
    from .export import export_run

    register("lipsync", export_run)


@hookimpl
def mimika_commands(cli: Any) -> None:
    from pipeline.cli.lazy import LazyCommand

    cli.add_command(
        LazyCommand(
            "export",
            "plugins.interop.cli:export_command",
            "Read a transcription and write it as OUTPUT's format says.",
        )
    )


def __getattr__(name: str) -> Any:
    """The public helpers, loaded on first use: loading the plugin (as `mimika --help` does)
    must not import the readers and numpy."""
    if name == "builtin_formats":
        from .formats import builtin_formats

        return builtin_formats
    if name == "export_run":
        from .export import export_run

        return export_run
    if name == "write_channel_csv":
        from .csv_export import write_channel_csv

        return write_channel_csv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
