"""Shared by the readers: decoding, number checks, the time policy, emotion marks.

Time policy (the same for every reader, see docs/interop.md):
- an error (ConfigError, `file:line: what is wrong`): a time that is negative, not
  a finite number, an end before its start, or a start before the previous start
  (out of order);
- normalised with a warning: a cue or interval that overlaps the next one is
  shortened to end where the next one starts (rounding in hand-made files does
  this all the time); one warning per file, naming the first line and the count.
"""

from __future__ import annotations

import bisect
import codecs
import json
import json.decoder
import json.scanner
import logging
import math
import re
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import replace
from pathlib import Path
from typing import TypeVar

from mimika.pipeline.api import (
    ConfigError,
    Emotion,
    Event,
    JsonBudget,
    Mark,
    Phoneme,
    Sentence,
    Transcript,
    Viseme,
    Word,
    atomic_output,
    canonical_emotion,
    check_media_seconds,
    known_emotion_names,
    limit,
    read_limited,
)
from mimika.pipeline.api import visemes as sets

log = logging.getLogger("mimika.plugins.interop")

SpanT = TypeVar("SpanT", Phoneme, Word, Sentence, Viseme)
"""The events with a settable `end` (a Mark's and an Emotion's end is derived)."""


def read_text(path: Path, latin1_fallback: bool = False) -> str:
    """The file as text: UTF-8 (a BOM is allowed), or UTF-16 when it starts with a BOM;
    `latin1_fallback` reads non-UTF-8 bytes as ISO Latin-1, as Praat itself does (its
    default output encoding writes Latin-1 when the text fits). At most max_file_bytes."""
    path = Path(path)
    raw = read_limited(path, int(limit("max_file_bytes")), str(path))
    if latin1_fallback and not raw.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
        try:
            raw.decode("utf-8-sig")
        except UnicodeDecodeError:
            return decode_text(raw.decode("latin-1").encode("utf-8"), path)
    return decode_text(raw, path)


def lines(text: str) -> Iterator[str]:
    """The lines of `text` (ended by \\n, \\r\\n or \\r) one at a time: `splitlines()` makes
    every line of a 32 MB file at once, hundreds of MB before a reader can refuse it."""
    start, size = 0, len(text)
    while start < size:
        end = text.find("\n", start)
        end = size if end < 0 else end
        line = text[start:end]
        start = end + 1
        line = line[:-1] if line.endswith("\r") else line
        if "\r" in line:
            yield from line.split("\r")
        else:
            yield line


def write_text_atomic(path: Path, text: str) -> None:
    with atomic_output(path) as tmp, tmp.open("w", encoding="utf-8", newline="") as out:
        out.write(text)


def decode_text(raw: bytes, path: Path) -> str:
    utf16 = raw.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE))
    encoding = "utf-16" if utf16 else "utf-8-sig"
    try:
        text = raw.decode(encoding)
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1 if encoding == "utf-8-sig" else 1
        name = "UTF-16" if encoding == "utf-16" else "UTF-8 (or UTF-16 with a byte-order mark)"
        raise ConfigError(f"{path}:{line}: not {name} text (bad byte at offset {exc.start})") from None
    if "\x00" in text:
        line = text[: text.index("\x00")].count("\n") + 1
        raise ConfigError(f"{path}:{line}: contains a NUL character (binary file, or UTF-16 without a BOM?)")
    return text


def number(value: object, where: str, what: str) -> float:
    """A finite JSON/text number; bools and strings are not numbers."""
    if isinstance(value, str):
        try:
            value = float(value.strip())
        except ValueError:
            raise ConfigError(f"{where}: {what} must be a number, got {value!r}") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where}: {what} must be a number, got {_short(value)}")
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f"{where}: {what} must be a finite number")
    return value


def time_value(value: object, where: str, what: str = "time", per_second: float = 1.0) -> float:
    """A time in seconds (`value / per_second`: 1000 for ms, 1e7 for 100 ns ticks), never
    negative, and within max_media_seconds: a later stage sizes arrays by it."""
    seconds = number(value, where, what) / per_second
    if seconds < 0:
        raise ConfigError(f"{where}: {what} is negative ({seconds:g} s)")
    check_media_seconds(seconds, where, what)
    return seconds


class EventBudget:
    """Counts what a reader collects, refusing the file once it holds more than max_events:
    checked as it goes, so a file of tiny lines cannot fill the memory first."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.cap = int(limit("max_events"))
        self.count = 0

    def take(self, where: str, count: int = 1) -> None:
        self.count += count
        if self.count > self.cap:
            raise ConfigError(
                f"{where}: more than {self.cap:,} events in this file"
                " (set MIMIKA_MAX_EVENTS to raise the limit)"
            )


def check_span(start: float, end: float, where: str) -> None:
    if end < start:
        raise ConfigError(f"{where}: ends ({end:g} s) before it starts ({start:g} s)")


def check_order(start: float, previous: float | None, where: str) -> None:
    if previous is not None and start < previous:
        raise ConfigError(
            f"{where}: out of order: starts at {start:g} s, before the previous one ({previous:g} s)"
        )


def clip_overlaps(spans: Sequence[SpanT], lines: Sequence[str], path: Path, what: str) -> list[SpanT]:
    """Shorten each span that runs past the next one's start; warn once per file.

    `spans` are in start order (checked by the caller); `lines[i]` locates spans[i].
    """
    out = list(spans)
    first: str | None = None
    count = 0
    for i in range(len(out) - 1):
        cur, nxt = out[i], out[i + 1]
        if cur.end > nxt.start:
            count += 1
            first = first or lines[i]
            out[i] = replace(cur, end=nxt.start)
    if count:
        log.warning(
            "%s: %s overlaps the next one; shortened to end where the next starts (%d in this file)",
            first,
            what,
            count,
        )
    return out


def _short(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


EMOTION_MARK = re.compile(r"^emotion:(?P<name>[^:]*)(?::(?P<level>[^:]*))?$", re.IGNORECASE)


def mark_event(start: float, name: str, where: str) -> Mark | Emotion:
    """A named mark, or an Emotion when the name is an emotion marker.

    Convention: `emotion:NAME` or `emotion:NAME:PERCENT` (0-100, a trailing % allowed)
    is an Emotion, and so is a mark that is just an emotion's name ("joy", "smile");
    a misspelt name after `emotion:` is an error naming the known ones. `emotion:0`
    (how Mimika's own SSML numbers its markers) stays a Mark: only the text says which.
    """
    match = EMOTION_MARK.match(name.strip())
    if match is None:
        canonical = canonical_emotion(name) if name.strip() else None
        return Emotion(start, canonical) if canonical else Mark(start, name)
    if match["name"].isdigit() and match["level"] is None:
        return Mark(start, name)  # Mimika's own SSML numbers its markers: emotion:0 needs the text
    canonical = canonical_emotion(match["name"])
    if canonical is None:
        raise ConfigError(
            f"{where}: unknown emotion {match['name']!r} in mark {name!r} "
            f"(known: {', '.join(known_emotion_names())})"
        )
    level = match["level"]
    intensity = 1.0
    if level is not None:
        try:
            percent = float(level.strip().rstrip("%"))
        except ValueError:
            raise ConfigError(f"{where}: emotion intensity {level!r} is not a percentage") from None
        if not 0 <= percent <= 100:
            raise ConfigError(f"{where}: emotion intensity {level!r} is not between 0 and 100")
        intensity = percent / 100.0
    return Emotion(start, canonical, intensity)


def emotion_mark_name(event: Emotion) -> str:
    """The mark name that `mark_event` reads back as `event`."""
    return f"emotion:{event.name}:{_percent(event.intensity)}"


def _percent(intensity: float) -> str:
    value = round(intensity * 100.0, 6)
    return f"{value:g}"


def sort_events(events: Iterable[Event]) -> tuple[Event, ...]:
    """Start order, stable, as the replay synthesizer and the mapper expect."""
    return tuple(sorted(events, key=lambda e: e.start))


def words_text(words: Sequence[Word]) -> tuple[str, list[Word]]:
    """Join word texts by spaces, pointing each word's char_start/char_end into the result."""
    parts: list[str] = []
    out: list[Word] = []
    pos = 0
    for word in words:
        if parts:
            pos += 1
        out.append(replace(word, char_start=pos, char_end=pos + len(word.text)))
        parts.append(word.text)
        pos += len(word.text)
    return " ".join(parts), out


class LineDict(dict):
    """A JSON object that knows the line it starts on, for `file:line` messages."""

    line: int = 1


def load_json(text: str, path: Path, first_line: int = 1) -> object:
    """Parse JSON, giving every object its line; mistakes become `file:line: ...`. Objects and
    lists together are capped at max_events + 1024, numbers at 8 x max_events, as they are made."""
    newlines = [i for i, c in enumerate(text) if c == "\n"]

    def line_of(pos: int) -> int:
        return bisect.bisect_left(newlines, pos) + first_line

    events = int(limit("max_events"))
    budget = JsonBudget(
        f"{path}:{first_line}",
        events + 1024,
        8 * events + 1024,
        " (set MIMIKA_MAX_EVENTS to raise the limit)",
    )

    def parse_object(s_and_end, strict, scan_once, object_hook, object_pairs_hook, memo=None):
        start = s_and_end[1] - 1
        budget.count_object()
        # JSONObject and JSONArray are json.decoder's own parsers, undocumented and not in typeshed
        value, end = json.decoder.JSONObject(  # type: ignore[attr-defined]
            s_and_end, strict, scan_once, None, object_pairs_hook, memo
        )
        obj = LineDict(value)
        obj.line = line_of(start)
        return obj, end

    def parse_array(s_and_end, scan_once):
        budget.count_object()
        return json.decoder.JSONArray(s_and_end, scan_once)  # type: ignore[attr-defined]

    decoder = json.JSONDecoder(
        parse_int=budget.number, parse_float=budget.number, parse_constant=budget.number
    )
    # the pure-Python scanner reads these hooks; JSONDecoder's stubs do not declare them
    decoder.parse_object = parse_object  # type: ignore[attr-defined]
    decoder.parse_array = parse_array  # type: ignore[attr-defined]
    decoder.scan_once = json.scanner.py_make_scanner(decoder)  # type: ignore[attr-defined]
    try:
        return decoder.decode(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(
            f"{path}:{exc.lineno + first_line - 1}: invalid JSON ({exc.msg} at column {exc.colno})"
        ) from None
    except RecursionError:
        raise ConfigError(f"{path}:{first_line}: JSON nested too deeply") from None
    except ValueError as exc:  # e.g. an integer with more digits than Python converts
        raise ConfigError(f"{path}:{first_line}: invalid JSON ({exc})") from None


def line_of(value: object, default: int = 1) -> int:
    return getattr(value, "line", default)


def run_visemes(transcript: Transcript) -> list[Viseme]:
    """The run's visemes: its Viseme events, or its phonemes mapped through sets.py."""
    visemes = [e for e in transcript.events if isinstance(e, Viseme)]
    if visemes:
        return sorted(visemes, key=lambda e: e.start)
    out: list[Viseme] = []
    for event in sorted((e for e in transcript.events if isinstance(e, Phoneme)), key=lambda e: e.start):
        alphabet = event.alphabet or transcript.alphabet
        try:
            names = sets.phoneme_to_visemes(event.symbol, alphabet)
        except ValueError as exc:
            raise ConfigError(f"phoneme {event.symbol!r}: {exc}") from None
        step = (event.end - event.start) / len(names) if names else 0.0
        for i, name in enumerate(names):
            end = event.end if i == len(names) - 1 else event.start + (i + 1) * step
            out.append(Viseme(event.start + i * step, end, name))
    return out
