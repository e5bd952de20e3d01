"""The transcript formats this plugin registers, in the order `pick_format` should try them
(compound extensions such as .azure.json before plain .json)."""

from __future__ import annotations

from mimika.pipeline.api import TranscriptFormat

from .azure import AzureVisemes
from .curves import LiveLinkCsv, MediaPipeBlendshapes
from .mbrola import MbrolaPho
from .polly import PollySpeechMarks
from .rhubarb import RhubarbJson, RhubarbTsv, RhubarbXml
from .textgrid import TextGrid


def builtin_formats() -> dict[str, TranscriptFormat]:
    formats: list[TranscriptFormat] = [
        AzureVisemes(),
        PollySpeechMarks(),
        RhubarbJson(),
        RhubarbTsv(),
        RhubarbXml(),
        TextGrid(),
        MbrolaPho(),
        LiveLinkCsv(),
        MediaPipeBlendshapes(),
    ]
    return {fmt.name: fmt for fmt in formats}
