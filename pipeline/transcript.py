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
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

from .channels import VISEMES
from .emotions import canonical_emotion
from .errors import ConfigError, MimikaError
from .events import EVENT_NAMES, EVENT_TYPES, Emotion, Event, Viseme, Word, events_end
from .files import atomic_output, read_limited
from .limits import check_events, check_file_size, check_media_seconds, limit

FORMAT_NAME = "mimika-transcript"
FORMAT_VERSION = 1
DEFAULT_SAMPLE_RATE = 22050
"""A transcript's sample rate when its file states none."""


@dataclass(frozen=True)
class Transcript:
    events: tuple[Event, ...]
    sample_rate: int = DEFAULT_SAMPLE_RATE
    text: str = ""
    alphabet: str = "espeak"
    timing: str = "recorded"
    audio_path: Path | None = None
    """The WAV beside the transcript, if there is one."""
    duration: float | None = field(default=None)
    """Length of the audio, or of the events when there is no audio."""
    audio_key: str = "audio"
    """The key of the file that named `audio_path` (e.g. metadata.soundFile), for error messages."""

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
    """The event's line; an optional field that is None (a word's confidence) is left out."""
    record = {"type": EVENT_NAMES[type(event)]}
    record.update({k: v for k, v in dataclasses.asdict(event).items() if v is not None})
    return record


STRING_FIELDS: dict[str, tuple[str, ...]] = {
    "phoneme": ("symbol", "alphabet"),
    "word": ("text",),
    "mark": ("name",),
    "emotion": ("name",),
    "viseme": ("name",),
}
INT_FIELDS: tuple[str, ...] = ("char_start", "char_end")


def event_from_json(record: dict, where: str) -> Event:
    """One event line, checked field by field against docs/transcript-format.md."""
    kind = record.get("type")
    if not isinstance(kind, str) or kind not in EVENT_TYPES:
        raise ConfigError(f"{where}: unknown event type {_short(kind)} (known: {', '.join(EVENT_TYPES)})")
    cls = EVENT_TYPES[kind]
    fields = {f.name: f for f in dataclasses.fields(cls)}
    values = {k: v for k, v in record.items() if k != "type"}
    unknown = set(values) - set(fields)
    if unknown:
        raise ConfigError(f"{where}: {kind} event has no field '{sorted(unknown)[0]}'")
    _check_field_types(kind, values, where)
    try:
        event = cls(**values)
    except TypeError as exc:
        raise ConfigError(f"{where}: {kind} event: {exc}") from None
    for name in ("start", "end", "intensity", "confidence"):
        value = getattr(event, name, 0.0) if name in fields else 0.0
        if value is None and name == "confidence":  # optional
            continue
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
            raise ConfigError(f"{where}: {kind} event: '{name}' must be a finite number")
    if isinstance(event, Word) and event.confidence is not None and not 0.0 <= event.confidence <= 1.0:
        raise ConfigError(f"{where}: word event: 'confidence' must be between 0 and 1")
    if event.start < 0 or event.end < event.start:
        raise ConfigError(f"{where}: {kind} event: times must satisfy 0 <= start <= end")
    check_media_seconds(event.end, where, f"{kind} event's end")
    return _checked_names(event, kind, where)


def _check_field_types(kind: str, values: dict, where: str) -> None:
    """Strings where the format has strings, whole numbers where it has offsets."""
    for name in STRING_FIELDS.get(kind, ()):
        if name in values and not isinstance(values[name], str):
            raise ConfigError(f"{where}: {kind} event: '{name}' must be a string, got {_short(values[name])}")
    for name in INT_FIELDS:
        value = values.get(name, -1)
        if not isinstance(value, int) or isinstance(value, bool) or value < -1:
            raise ConfigError(f"{where}: {kind} event: '{name}' must be a whole number >= -1")


def _checked_names(event: Event, kind: str, where: str) -> Event:
    """Viseme names from the canonical set, emotions by name (aliases made canonical), 0..1."""
    if isinstance(event, Viseme) and event.name not in VISEMES:
        raise ConfigError(
            f"{where}: viseme event: unknown viseme {_short(event.name)} (known: {' '.join(VISEMES)})"
        )
    if isinstance(event, Emotion):
        canonical = canonical_emotion(event.name)
        if canonical is None:
            raise ConfigError(f"{where}: emotion event: unknown emotion {_short(event.name)}")
        if not 0.0 <= event.intensity <= 1.0:
            raise ConfigError(f"{where}: emotion event: 'intensity' must be between 0 and 1")
        if canonical != event.name:
            return dataclasses.replace(event, name=canonical)
    return event


def _short(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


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
    raw = read_limited(path, int(limit("max_file_bytes")), str(path))
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 (byte {exc.start})") from None
    numbered = _nonblank_lines(text)
    first = next(numbered, None)
    if first is None:
        raise ConfigError(f"{path}:1: empty file, expected a {FORMAT_NAME} header line")
    header = _read_header(first[1], path, first[0])
    cap = int(limit("max_events"))
    events: list[Event] = []
    for number, line in numbered:
        if len(events) >= cap:
            check_events(cap + 1, f"{path}:{number}")
        record = load_json_line(line, path, number)
        if not isinstance(record, dict):
            raise ConfigError(f"{path}:{number}: expected a JSON object")
        events.append(event_from_json(record, f"{path}:{number}"))
    audio = header.get("audio")
    return Transcript(
        events=tuple(sorted(events, key=lambda e: e.start)),
        sample_rate=header["sample_rate"],
        text=header["text"],
        alphabet=header["alphabet"],
        timing=header["timing"],
        audio_path=(path.parent / audio) if isinstance(audio, str) and audio else None,
        duration=header["duration"],
    )


SLICE_CHARS = 1 << 20


def _nonblank_lines(text: str) -> Iterator[tuple[int, str]]:
    """(number, line) for each line with something on it, split at \\n only (JSON strings may
    hold U+0085 or U+2028, where splitlines() would split). Split about 1 MB at a time, so
    ten million lines are never one list, and blank runs are skipped quickly."""
    number, start, size = 1, 0, len(text)
    while start <= size:
        end = text.find("\n", min(start + SLICE_CHARS, size))
        end = size if end < 0 else end
        parts = text[start:end].split("\n")
        yield from ((number + i, line) for i, line in enumerate(parts) if line.strip())
        number += len(parts)
        start = end + 1


def _read_header(line: str, path: Path, number: int) -> dict:
    """The header line, every key of the right type (defaults filled in), or `file:line: key: ...`."""
    where = f"{path}:{number}"
    header = load_json_line(line, path, number)
    if not isinstance(header, dict) or header.get("format") != FORMAT_NAME:
        raise ConfigError(f"{where}: first line is not a {FORMAT_NAME} header")
    version = header.get("version")
    if type(version) is not int or version != FORMAT_VERSION:
        raise ConfigError(
            f"{where}: version: unsupported version {_short(version)} (expected {FORMAT_VERSION})"
        )
    out = dict(header)
    sample_rate = header.get("sample_rate", 22050)
    if type(sample_rate) is not int or not 1000 <= sample_rate <= 384000:
        raise ConfigError(f"{where}: sample_rate must be an integer between 1000 and 384000")
    out["sample_rate"] = sample_rate
    for key, default in (("text", ""), ("alphabet", "espeak"), ("timing", "recorded")):
        value = header.get(key, default)
        if not isinstance(value, str):
            raise ConfigError(f"{where}: {key}: must be a string, got {_short(value)}")
        out[key] = value
    audio = header.get("audio")
    if audio is not None and not isinstance(audio, str):
        raise ConfigError(f"{where}: audio: must be the WAV's file name or null, got {_short(audio)}")
    duration = header.get("duration")
    if duration is not None:
        if (
            not isinstance(duration, (int, float))
            or isinstance(duration, bool)
            or not math.isfinite(duration)
        ):
            raise ConfigError(
                f"{where}: duration: must be a finite number of seconds, got {_short(duration)}"
            )
        if duration < 0:
            raise ConfigError(f"{where}: duration: is negative ({duration:g} s)")
        check_media_seconds(duration, where, "duration")
        duration = float(duration)
    out["duration"] = duration
    return out


def check_transcript(transcript: Transcript, where: str) -> Transcript:
    """What every reader's result must satisfy before anything is sized by it: at most
    `max_events` events, finite times and a media length within `max_media_seconds`."""
    check_events(len(transcript.events), where)
    for event in transcript.events:
        end = getattr(event, "end", event.start)
        if not (math.isfinite(event.start) and math.isfinite(end)) or event.start < 0 or end < event.start:
            raise ConfigError(f"{where}: an event at {event.start!r} s has times out of order or not finite")
    duration = transcript.duration
    if duration is not None and not (math.isfinite(duration) and duration >= 0):
        raise ConfigError(f"{where}: duration is not a finite number of seconds >= 0 ({duration!r})")
    check_media_seconds(max(transcript.end_time(), events_end(transcript.events)), where, "the end")
    return transcript


def confine_audio(transcript: Transcript, path: Path, allow_outside: bool = False) -> Path | None:
    """The WAV the transcript names, refused when it lies outside the transcript's own folder
    (a received file must not pick any WAV on the machine) unless `allow_outside`."""
    audio = transcript.audio_path
    if audio is None or allow_outside:
        return audio
    folder = Path(path).resolve().parent
    try:
        target = Path(audio).resolve()  # readers join the name to the transcript's folder
    except (OSError, RuntimeError, ValueError):
        target = None
    if target is None or not target.is_relative_to(folder):
        raise ConfigError(
            f"{path}: {transcript.audio_key}: {str(audio)!r} is outside the transcript's folder"
            f" (pass --audio FILE, or --allow-outside-audio to follow it)"
        )
    return audio


def load_transcript(path: Path, formats: dict[str, TranscriptFormat], name: str | None = None) -> Transcript:
    """Read `path` with the format its name (or `name`) picks, checked against the limits;
    a plugin reader's own exception becomes a one-line error naming the file."""
    path = Path(path)
    try:
        check_file_size(path.stat().st_size, str(path))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror or exc})") from None
    reader = pick_format(path, formats, name)
    try:
        transcript = reader.read(path)
    except MimikaError:
        raise
    except RecursionError:
        raise ConfigError(f"{path}: nested too deeply to read") from None
    except (ValueError, TypeError, KeyError, IndexError, OverflowError, UnicodeError) as exc:
        raise ConfigError(f"{path}: cannot read as {reader.name} ({type(exc).__name__}: {exc})") from None
    return check_transcript(transcript, str(path))


class JsonBudget:
    """Counts the objects and numbers a JSON parse makes, and stops it past its caps: 32 MB
    of `{},` is ten million dicts (5.7 GB) before any reader could count its events."""

    def __init__(self, where: str, objects: int, values: int, hint: str = "") -> None:
        self.where, self.max_objects, self.max_values, self.hint = where, objects, values, hint
        self.objects = self.values = 0

    def count_object(self) -> None:
        self.objects += 1
        if self.objects > self.max_objects:
            raise ConfigError(f"{self.where}: more than {self.max_objects:,} JSON objects{self.hint}")

    def pairs(self, pairs: list) -> dict:
        self.count_object()
        return dict(pairs)

    def number(self, text: str) -> int | float:
        self.values += 1
        if self.values > self.max_values:
            raise ConfigError(f"{self.where}: more than {self.max_values:,} JSON numbers{self.hint}")
        return (
            float(text)
            if any(c in text for c in ".eE") or text in ("NaN", "Infinity", "-Infinity")
            else int(text)
        )


LINE_OBJECTS, LINE_NUMBERS = 16, 256
"""What one line of a JSON Lines format may hold: an event or a header is one flat object."""


def load_json_line(line: str, path: Path, number: int) -> object:
    """One line of JSON Lines; any failure is `file:line: what is wrong`."""
    containers = line.count("{") + line.count("[")
    if containers > limit("max_text_bytes") + LINE_OBJECTS:  # lists pass no hook: bound them by count
        raise ConfigError(f"{path}:{number}: more than {containers - 1:,} brackets on one line")
    hooks: dict = {}
    if containers > LINE_OBJECTS or line.count(",") > LINE_NUMBERS:  # else the commas bound the values
        budget = JsonBudget(
            f"{path}:{number}", LINE_OBJECTS, LINE_NUMBERS, " on one line (an event is one flat object)"
        )
        hooks = {"object_pairs_hook": budget.pairs, "parse_int": budget.number, "parse_float": budget.number}
        hooks["parse_constant"] = budget.number
    try:
        return json.loads(line, **hooks)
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


def pick_writer(
    path: Path, formats: dict[str, TranscriptFormat], name: str | None = None
) -> TranscriptFormat:
    """The writable format named `name`, else the writable one with the longest extension `path`
    ends with (x.azure.json is Azure's, not plain .json): what an exporter writes a file with."""
    writable = {n: f for n, f in formats.items() if getattr(f, "can_write", False)}
    if name is not None:
        if name not in writable:
            raise ConfigError(
                f"cannot write transcript format '{name}' (writable: {', '.join(sorted(writable))})"
            )
        return writable[name]
    filename = Path(path).name.lower()
    best: tuple[int, TranscriptFormat] | None = None
    for fmt in writable.values():
        for ext in fmt.extensions:
            if filename.endswith(ext.lower()) and (best is None or len(ext) > best[0]):
                best = (len(ext), fmt)
    if best is None:
        known = sorted({e for f in writable.values() for e in f.extensions} | {".csv"})
        raise ConfigError(f"{path}: cannot tell what to export by this extension (known: {', '.join(known)})")
    return best[1]
