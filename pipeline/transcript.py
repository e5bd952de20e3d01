"""Recorded transcriptions in the project's own format, and the format registry's contract.

A transcription is JSON Lines: a header object, then one event per line, next to
a WAV file. Header: {"format": "mimika-transcript", "version": 1, "sample_rate":
22050, "text": "...", "alphabet": "espeak", "audio": "hello.wav", "timing":
"exact"}. Events: {"type": "phoneme", "start": 0.1, "end": 0.18, "symbol": "h"},
and likewise word (text, char_start, char_end), sentence, mark (name), emotion
(name, intensity), viseme (name). Times are seconds on the audio's timeline.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

from .errors import ConfigError
from .events import EVENT_NAMES, EVENT_TYPES, Event, events_end
from .files import atomic_output

FORMAT_NAME = "mimika-transcript"
FORMAT_VERSION = 1


@dataclass(frozen=True)
class Transcript:
    events: tuple[Event, ...]
    sample_rate: int = 22050
    text: str = ""
    alphabet: str = "espeak"
    timing: str = "recorded"
    audio_path: Path | None = None
    """The WAV beside the transcript, if there is one."""
    duration: float | None = field(default=None)
    """Length of the audio, or of the events when there is no audio."""

    def end_time(self) -> float:
        if self.duration is not None:
            return self.duration
        return events_end(self.events)


@runtime_checkable
class TranscriptFormat(Protocol):
    """What `mimika_transcript_formats` registers: a reader, and a writer where the format allows."""

    name: str
    extensions: tuple[str, ...]
    can_write: bool

    def read(self, path: Path) -> Transcript: ...

    def write(self, transcript: Transcript, path: Path) -> None: ...


def event_to_json(event: Event) -> dict:
    record = {"type": EVENT_NAMES[type(event)]}
    record.update(dataclasses.asdict(event))
    return record


def event_from_json(record: dict, where: str) -> Event:
    kind = record.get("type")
    cls = EVENT_TYPES.get(kind) if isinstance(kind, str) else None
    if cls is None:
        raise ConfigError(f"{where}: unknown event type {kind!r} (known: {', '.join(EVENT_TYPES)})")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    values = {k: v for k, v in record.items() if k != "type"}
    unknown = set(values) - set(fields)
    if unknown:
        raise ConfigError(f"{where}: {kind} event has no field '{sorted(unknown)[0]}'")
    try:
        event = cls(**values)
    except TypeError as exc:
        raise ConfigError(f"{where}: {kind} event: {exc}") from None
    for name in ("start", "end", "intensity"):
        value = getattr(event, name, 0.0) if name in fields else 0.0
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
            raise ConfigError(f"{where}: {kind} event: '{name}' must be a finite number")
    if event.start < 0 or event.end < event.start:
        raise ConfigError(f"{where}: {kind} event: times must satisfy 0 <= start <= end")
    return event


def write_transcript(transcript: Transcript, path: Path, audio_name: str | None = None) -> None:
    """Write the JSON Lines file atomically; `audio_name` is the WAV's name relative to it."""
    path = Path(path)
    header = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "sample_rate": transcript.sample_rate,
        "text": transcript.text,
        "alphabet": transcript.alphabet,
        "timing": transcript.timing,
        "audio": audio_name,
        "duration": transcript.duration,
    }
    lines = [json.dumps(header, ensure_ascii=False)]
    lines += [json.dumps(event_to_json(e), ensure_ascii=False) for e in transcript.events]
    with atomic_output(path) as tmp:
        tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")


def read_transcript(path: Path) -> Transcript:
    """Read the project's format; every mistake is reported as `file:line: what is wrong`."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 (byte {exc.start})") from None
    lines = [
        (n, line) for n, line in enumerate(text.split("\n"), 1) if line.strip()
    ]  # not splitlines: JSON strings may hold U+0085
    if not lines:
        raise ConfigError(f"{path}:1: empty file, expected a {FORMAT_NAME} header line")
    header = load_json_line(lines[0][1], path, lines[0][0])
    if not isinstance(header, dict) or header.get("format") != FORMAT_NAME:
        raise ConfigError(f"{path}:{lines[0][0]}: first line is not a {FORMAT_NAME} header")
    if header.get("version") != FORMAT_VERSION:
        raise ConfigError(f"{path}:{lines[0][0]}: unsupported version {header.get('version')!r}")
    sample_rate = header.get("sample_rate", 22050)
    if not isinstance(sample_rate, int) or isinstance(sample_rate, bool) or not 1000 <= sample_rate <= 384000:
        raise ConfigError(f"{path}:{lines[0][0]}: sample_rate must be an integer between 1000 and 384000")
    events = []
    for number, line in lines[1:]:
        record = load_json_line(line, path, number)
        if not isinstance(record, dict):
            raise ConfigError(f"{path}:{number}: expected a JSON object")
        events.append(event_from_json(record, f"{path}:{number}"))
    audio = header.get("audio")
    duration = header.get("duration")
    return Transcript(
        events=tuple(sorted(events, key=lambda e: e.start)),
        sample_rate=sample_rate,
        text=str(header.get("text", "")),
        alphabet=str(header.get("alphabet", "espeak")),
        timing=str(header.get("timing", "recorded")),
        audio_path=(path.parent / audio) if isinstance(audio, str) and audio else None,
        duration=float(duration)
        if isinstance(duration, (int, float)) and not isinstance(duration, bool)
        else None,
    )


def load_json_line(line: str, path: Path, number: int) -> object:
    """One line of JSON Lines; any failure is `file:line: what is wrong`."""
    try:
        return json.loads(line)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{path}:{number}: invalid JSON ({exc.msg} at column {exc.colno})") from None
    except RecursionError:
        raise ConfigError(f"{path}:{number}: JSON nested too deeply") from None
    except ValueError as exc:  # e.g. an integer with more digits than Python converts
        raise ConfigError(f"{path}:{number}: invalid JSON ({exc})") from None


class MimikaFormat:
    """The project's own format, registered as "mimika" for `.jsonl` files."""

    name = "mimika"
    extensions: tuple[str, ...] = (".jsonl",)
    can_write = True

    def read(self, path: Path) -> Transcript:
        return read_transcript(path)

    def write(self, transcript: Transcript, path: Path) -> None:
        audio = transcript.audio_path
        write_transcript(
            transcript, path, audio_name=os.path.relpath(audio, Path(path).parent) if audio else None
        )


def pick_format(
    path: Path, formats: dict[str, TranscriptFormat], name: str | None = None
) -> TranscriptFormat:
    """The format named `name`, or the one whose extension `path` has."""
    if name is not None:
        if name not in formats:
            raise ConfigError(f"unknown transcript format '{name}' (known: {', '.join(sorted(formats))})")
        return formats[name]
    name_lower = Path(path).name.lower()
    matches = [
        (len(ext), fmt)
        for fmt in formats.values()
        for ext in fmt.extensions
        if name_lower.endswith(ext.lower())
    ]
    if matches:
        return max(matches, key=lambda match: match[0])[1]  # x.azure.json is Azure's, not plain .json
    known = ", ".join(sorted({ext for f in formats.values() for ext in f.extensions}))
    raise ConfigError(f"{path}: no transcript format reads this extension (known: {known}; or pass --format)")
