"""Interop: read the lip-sync and alignment files other programs write (Rhubarb Lip Sync,
Amazon Polly speech marks, Azure viseme events, Praat TextGrid, MBROLA .pho), drive the
face from ARKit curves (Live Link Face CSV, MediaPipe blendshapes: the arkit-curves mapper), and
export a run as Rhubarb JSON/TSV/XML, those formats, or per-frame channel weights (CSV).
See docs/interop.md."""

from __future__ import annotations

from typing import Any

from mimika.pipeline.api import (
    Deferred,
    RegisterExporter,
    RegisterMapper,
    RegisterTranscriptFormat,
    hookimpl,
    lazy_attributes,
)

__all__ = ["builtin_formats", "export_run", "transcript_formats", "write_channel_csv"]


FORMATS = {
    "azure-visemes": "azure:AzureVisemes",
    "polly": "polly:PollySpeechMarks",
    "rhubarb-json": "rhubarb:RhubarbJson",
    "rhubarb-tsv": "rhubarb:RhubarbTsv",
    "rhubarb-xml": "rhubarb:RhubarbXml",
    "textgrid": "textgrid:TextGrid",
    "mbrola": "mbrola:MbrolaPho",
    "livelink-csv": "curves:LiveLinkCsv",
    "mediapipe-blendshapes": "curves:MediaPipeBlendshapes",
}
"""Each format's class by name, in the order `pick_format` tries them (compound extensions
such as .azure.json before plain .json), as `formats.builtin_formats` lists them."""


@hookimpl
def mimika_transcript_formats(register: RegisterTranscriptFormat) -> None:
    for name, target in FORMATS.items():
        register(name, Deferred(f"{__name__}.{target}", call=True))


@hookimpl
def mimika_mappers(register: RegisterMapper) -> None:
    register("arkit-curves", Deferred(f"{__name__}.curves_mapper:ArkitCurvesMapper"))


@hookimpl
def mimika_exporters(register: RegisterExporter) -> None:
    register("lipsync", Deferred(f"{__name__}.export:export_run"))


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
