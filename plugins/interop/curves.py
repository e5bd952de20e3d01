"""Choosing a curves reader, and the curves files as transcriptions with no events.

As transcript formats (`livelink-csv`, `mediapipe-blendshapes`) the files give the
replay synthesizer its timeline: `render --transcript take.csv --audio take.wav` plays
the WAV (or, without one, lasts as long as the take), while the `arkit-curves` mapper
reads the same file for the face.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from mimika.pipeline.api import ConfigError, Transcript

from .arkit import Curves
from .livelink import read_livelink
from .mediapipe import read_mediapipe

CurvesFormat = Literal["auto", "livelink", "mediapipe"]
LIVELINK_EXTENSIONS: tuple[str, ...] = (".csv",)
MEDIAPIPE_EXTENSIONS: tuple[str, ...] = (".blendshapes.jsonl", ".blendshapes.json")


def load_curves(path: Path, fmt: CurvesFormat = "auto", fps: float | None = None) -> Curves:
    """Read `path` as the format named, or (auto) as its extension says."""
    path = Path(path)
    if fmt == "auto":
        name = path.name.lower()
        if name.endswith(LIVELINK_EXTENSIONS):
            fmt = "livelink"
        elif name.endswith((*MEDIAPIPE_EXTENSIONS, ".json", ".jsonl")):
            fmt = "mediapipe"
        else:
            raise ConfigError(
                f"{path}: cannot tell the curves format by the extension (.csv is Live Link Face,"
                " .json/.jsonl MediaPipe); set format: livelink or mediapipe"
            )
    return read_livelink(path, fps) if fmt == "livelink" else read_mediapipe(path)


class _CurvesTranscript:
    """A curves file read as a transcription: no events, the take's duration."""

    name = ""
    extensions: tuple[str, ...] = ()
    can_write = False
    fmt: CurvesFormat = "auto"

    def read(self, path: Path) -> Transcript:
        curves = load_curves(path, self.fmt)
        return Transcript(events=(), timing="recorded", duration=curves.duration)

    def write(self, transcript: Transcript, path: Path) -> None:
        raise ConfigError(f"{path}: {self.name} is read only")


class LiveLinkCsv(_CurvesTranscript):
    name = "livelink-csv"
    extensions = LIVELINK_EXTENSIONS
    fmt: CurvesFormat = "livelink"


class MediaPipeBlendshapes(_CurvesTranscript):
    name = "mediapipe-blendshapes"
    extensions = MEDIAPIPE_EXTENSIONS
    fmt: CurvesFormat = "mediapipe"
