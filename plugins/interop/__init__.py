"""Interop: read the lip-sync and alignment files other programs write (Rhubarb Lip Sync,
Amazon Polly speech marks, Azure viseme events, Praat TextGrid, MBROLA .pho), and
export a run as Rhubarb JSON/TSV/XML, those formats, or per-frame channel weights (CSV).
See docs/interop.md."""

from pipeline.hookspecs import hookimpl

from .csv_export import write_channel_csv
from .export import export_run
from .formats import builtin_formats

__all__ = ["builtin_formats", "export_run", "write_channel_csv"]


@hookimpl
def mimika_transcript_formats(register):
    for name, fmt in builtin_formats().items():
        register(name, fmt)


@hookimpl
def mimika_commands(cli):
    from .cli import export_command

    if "export" not in getattr(cli, "commands", {}):
        cli.add_command(export_command)
