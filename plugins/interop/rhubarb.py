"""Rhubarb Lip Sync results: JSON, TSV and XML, read and written.

Mouth cues become Viseme events through sets.from_rhubarb (A-H, X). A TSV line is
a cue's start and shape; each cue ends where the next starts, and the last one
(Rhubarb's closing X) lasts no time and marks the end. The writers tile the
timeline from 0: gaps become X, touching cues of one shape are merged, and
phonemes (when the run has no visemes) go through phoneme_to_visemes first, a
glide's visemes sharing its time.
"""

from __future__ import annotations

import json
import xml.parsers.expat
from collections.abc import Sequence
from pathlib import Path, PureWindowsPath
from xml.sax.saxutils import escape

from mimika.pipeline.api import (
    DEFAULT_SAMPLE_RATE,
    ConfigError,
    Event,
    Transcript,
    Viseme,
    events_end,
    wav_info,
)
from mimika.pipeline.api import visemes as sets

from .alphabets import converted
from .common import (
    EventBudget,
    check_order,
    check_span,
    clip_overlaps,
    line_of,
    lines,
    load_json,
    read_text,
    run_visemes,
    sort_events,
    time_value,
    write_text_atomic,
)


def _cues_to_events(cues: list[tuple[float, float, str, str]], path: Path) -> list[Viseme]:
    """(start, end, shape, where) in file order -> checked Viseme events."""
    events: list[Viseme] = []
    lines: list[str] = []
    previous: float | None = None
    for start, end, shape, where in cues:
        check_span(start, end, where)
        check_order(start, previous, where)
        previous = start
        events.append(Viseme(start, end, converted(sets.from_rhubarb, shape, where)))
        lines.append(where)
    return clip_overlaps(events, lines, path, "mouth cue")


def sound_file(name: object, path: Path) -> Path | None:
    """The sound file a result names, if it exists: as written (relative to the result's
    folder) when that stays inside the folder, else by its bare name beside the result
    (Rhubarb writes absolute paths), else as written anywhere: the replay refuses that
    one unless told to follow it (pipeline.transcript.confine_audio)."""
    if not isinstance(name, str) or not name.strip():
        return None
    named = Path(name)
    written = named if named.is_absolute() else path.parent / named
    beside = path.parent / PureWindowsPath(name).name
    inside = _inside(written, path.parent)
    for candidate in (written, beside) if inside else (beside, written):
        try:
            if candidate.is_file():
                return candidate
        except (OSError, ValueError):
            continue
    return None


def _inside(candidate: Path, folder: Path) -> bool:
    try:
        return candidate.resolve().is_relative_to(folder.resolve())
    except (OSError, RuntimeError, ValueError):
        return False


def _wav_rate(path: Path | None) -> int:
    """The sound file's sample rate (so an export to .jsonl states it), else the default."""
    if path is not None:
        try:
            return wav_info(path).rate
        except ConfigError:
            pass  # the replay reads it again and reports what is wrong with it
    return DEFAULT_SAMPLE_RATE


def _transcript(
    events: Sequence[Event], duration: float | None, audio: Path | None, audio_key: str = "soundFile"
) -> Transcript:
    end = events_end(events)
    return Transcript(
        audio_key=audio_key,
        events=sort_events(events),
        sample_rate=_wav_rate(audio),
        alphabet="viseme",
        timing="recorded",
        audio_path=audio,
        duration=duration if duration is not None and duration >= end else None,
    )


def sniff_json(text: str):
    """The Azure or Polly reader when a `.json` file clearly holds their events, else None."""
    head = text.lstrip()
    if head.startswith("["):
        from .azure import AzureVisemes

        return AzureVisemes()
    first = head.split("\n", 1)[0]
    if first.startswith("{") and '"mouthCues"' not in first:
        try:
            record = json.loads(first)
        except (ValueError, RecursionError):
            return None
        if isinstance(record, dict) and any(k in record for k in ("audioOffset", "AudioOffset")):
            from .azure import AzureVisemes

            return AzureVisemes()
        if isinstance(record, dict) and "time" in record and "type" in record:
            from .polly import PollySpeechMarks

            return PollySpeechMarks()
    return None


class RhubarbJson:
    """Rhubarb's `-f json` result; the metadata's soundFile becomes the audio when it exists."""

    name = "rhubarb-json"
    extensions: tuple[str, ...] = (".json",)
    can_write = True

    def read(self, path: Path) -> Transcript:
        path = Path(path)
        text = read_text(path)
        other = sniff_json(text)
        if other is not None:  # a plain .json that holds Azure or Polly events
            return other.read(path)
        data = load_json(text, path)
        if not isinstance(data, dict):
            raise ConfigError(f"{path}:1: expected a JSON object with 'mouthCues'")
        cue_list = data.get("mouthCues")
        if not isinstance(cue_list, list):
            raise ConfigError(f"{path}:{line_of(data)}: expected a 'mouthCues' list")
        metadata = data.get("metadata", {})
        if not isinstance(metadata, dict):
            raise ConfigError(f"{path}:{line_of(data)}: 'metadata' must be an object")
        EventBudget(path).take(f"{path}:{line_of(data)}", len(cue_list))
        cues = []
        for cue in cue_list:
            where = f"{path}:{line_of(cue, line_of(data))}"
            if not isinstance(cue, dict):
                raise ConfigError(f"{where}: a mouth cue must be an object with start, end, value")
            for key in ("start", "end", "value"):
                if key not in cue:
                    raise ConfigError(f"{where}: mouth cue has no '{key}'")
            if not isinstance(cue["value"], str):
                raise ConfigError(f"{where}: mouth cue 'value' must be a string like \"X\"")
            cues.append((time_value(cue["start"], where, "start"), time_value(cue["end"], where, "end"),
                         cue["value"], where))  # fmt: skip
        duration = None
        if metadata.get("duration") is not None:
            duration = time_value(metadata["duration"], f"{path}:{line_of(metadata)}", "metadata.duration")
        audio = sound_file(metadata.get("soundFile"), path)
        return _transcript(_cues_to_events(cues, path), duration, audio, "metadata.soundFile")

    def write(self, transcript: Transcript, path: Path) -> None:
        cues, duration = rhubarb_cues(transcript)
        data = {
            "metadata": {
                "soundFile": str(transcript.audio_path) if transcript.audio_path else "",
                "duration": round(duration, 3),
            },
            "mouthCues": [{"start": round(s, 3), "end": round(e, 3), "value": v} for s, e, v in cues],
        }
        write_text_atomic(Path(path), json.dumps(data, indent=2) + "\n")


class RhubarbTsv:
    """Rhubarb's `-f tsv` result: `start<TAB>shape` per line."""

    name = "rhubarb-tsv"
    extensions: tuple[str, ...] = (".tsv",)
    can_write = True

    def read(self, path: Path) -> Transcript:
        path = Path(path)
        starts: list[tuple[float, str, str]] = []
        budget = EventBudget(path)
        for number, raw in enumerate(lines(read_text(path)), 1):
            if not raw.strip():
                continue
            where = f"{path}:{number}"
            budget.take(where)
            fields = raw.split()
            if len(fields) != 2:
                raise ConfigError(f"{where}: expected 'start<TAB>shape', got {raw.strip()[:40]!r}")
            starts.append((time_value(fields[0], where, "start"), fields[1], where))
        cues = []
        for i, (start, shape, where) in enumerate(starts):
            end = starts[i + 1][0] if i + 1 < len(starts) else start
            check_order(end, start, starts[i + 1][2] if i + 1 < len(starts) else where)
            cues.append((start, end, shape, where))
        events = _cues_to_events(cues, path)
        return _transcript(events, events_end(events), None)

    def write(self, transcript: Transcript, path: Path) -> None:
        cues, duration = rhubarb_cues(transcript)
        lines = [f"{s:.3f}\t{v}" for s, _e, v in cues]
        if not cues or cues[-1][2] != "X" or cues[-1][1] > cues[-1][0]:
            lines.append(f"{duration:.3f}\tX")
        write_text_atomic(Path(path), "\n".join(lines) + "\n")


class RhubarbXml:
    """Rhubarb's `-f xml` result: <rhubarbResult><metadata/><mouthCues><mouthCue start end>X ..."""

    name = "rhubarb-xml"
    extensions: tuple[str, ...] = (".xml",)
    can_write = True

    def read(self, path: Path) -> Transcript:
        path = Path(path)
        parser = _CueParser(path)
        parser.parse(read_text(path))
        audio = sound_file(parser.sound, path)
        return _transcript(_cues_to_events(parser.cues, path), parser.duration, audio, "<soundFile>")

    def write(self, transcript: Transcript, path: Path) -> None:
        cues, duration = rhubarb_cues(transcript)
        sound = escape(str(transcript.audio_path)) if transcript.audio_path else ""
        lines = [
            '<?xml version="1.0" encoding="utf-8"?>',
            "<rhubarbResult>",
            "  <metadata>",
            f"    <soundFile>{sound}</soundFile>",
            f"    <duration>{duration:.3f}</duration>",
            "  </metadata>",
            "  <mouthCues>",
            *(f'    <mouthCue start="{s:.3f}" end="{e:.3f}">{v}</mouthCue>' for s, e, v in cues),
            "  </mouthCues>",
            "</rhubarbResult>",
        ]
        write_text_atomic(Path(path), "\n".join(lines) + "\n")


class _CueParser:
    """Expat, so every cue knows its line; DTDs are refused (no entity expansion bombs)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.cues: list[tuple[float, float, str, str]] = []
        self.duration: float | None = None
        self.sound: str | None = None
        self._stack: list[str] = []
        self._text: list[str] = []
        self._cue: tuple[float, float, str] | None = None
        self._budget = EventBudget(path)
        self._parser = xml.parsers.expat.ParserCreate()
        self._parser.StartElementHandler = self._start
        self._parser.EndElementHandler = self._end
        self._parser.CharacterDataHandler = self._text.append
        self._parser.StartDoctypeDeclHandler = self._doctype

    def where(self) -> str:
        return f"{self.path}:{self._parser.CurrentLineNumber}"

    def parse(self, text: str) -> None:
        try:
            self._parser.Parse(text, True)
        except xml.parsers.expat.ExpatError as exc:
            message = xml.parsers.expat.ErrorString(exc.code)
            raise ConfigError(f"{self.path}:{exc.lineno}: invalid XML ({message})") from None
        except RecursionError:  # pragma: no cover - expat does not recurse in Python
            raise ConfigError(f"{self.path}:1: XML nested too deeply") from None

    def _doctype(self, *args) -> None:
        raise ConfigError(f"{self.where()}: a DOCTYPE is not allowed in a Rhubarb result")

    def _start(self, name: str, attrs: dict[str, str]) -> None:
        if not self._stack and name != "rhubarbResult":
            raise ConfigError(f"{self.where()}: root element is <{name}>, expected <rhubarbResult>")
        self._stack.append(name)
        self._text.clear()
        if name == "mouthCue":
            where = self.where()
            self._budget.take(where)
            for key in ("start", "end"):
                if key not in attrs:
                    raise ConfigError(f"{where}: <mouthCue> has no '{key}' attribute")
            start, end = time_value(attrs["start"], where, "start"), time_value(attrs["end"], where, "end")
            self._cue = (start, end, where)

    def _end(self, name: str) -> None:
        text = "".join(self._text).strip()
        parent = self._stack[-2] if len(self._stack) > 1 else None
        if name == "mouthCue" and self._cue is not None:
            start, end, where = self._cue
            self.cues.append((start, end, text, where))
            self._cue = None
        elif name == "duration" and parent == "metadata" and text:
            self.duration = time_value(text, self.where(), "metadata duration")
        elif name == "soundFile" and parent == "metadata":
            self.sound = text
        self._stack.pop()
        self._text.clear()


def rhubarb_cues(transcript: Transcript) -> tuple[list[tuple[float, float, str]], float]:
    """Contiguous (start, end, letter) cues from 0 to the end, and that end."""
    visemes = run_visemes(transcript)
    duration = max(transcript.end_time(), events_end(visemes))
    cues: list[tuple[float, float, str]] = []
    t = 0.0
    for event in visemes:
        start = max(event.start, t)
        end = max(event.end, start)
        if start > t:
            _append(cues, t, start, "X")
        if end > start or (end == duration and event is visemes[-1]):
            _append(cues, start, end, sets.to_rhubarb(event.name))
        t = max(t, end)
    if duration > t:
        _append(cues, t, duration, "X")
    return cues, duration


def _append(cues: list[tuple[float, float, str]], start: float, end: float, letter: str) -> None:
    if cues and cues[-1][2] == letter and cues[-1][1] == start:
        cues[-1] = (cues[-1][0], end, letter)
    else:
        cues.append((start, end, letter))
