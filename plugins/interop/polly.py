"""Amazon Polly speech marks: JSON Lines of {"time": ms, "type": ..., "start": byte,
"end": byte, "value": ...}, types sentence, word, viseme and ssml.

Polly gives start times only, so: a viseme lasts until the next viseme (the last
one, Polly's closing "sil", lasts no time); a word lasts until the next word or
sentence, cut short by a "sil" viseme inside it; a sentence until the next
sentence or the last mark. ssml marks become Mark events, or Emotion events when
named `emotion:NAME[:PERCENT]` or just an emotion's name (common.mark_event).
The start/end byte offsets point into the text Polly was given; the sentence
and word values are put back at those offsets to rebuild that text (gaps are
spaces), so each Word's char_start/char_end index Transcript.text.
"""

from __future__ import annotations

import bisect
import dataclasses
import json
from pathlib import Path

from mimika.pipeline.api import (
    ConfigError,
    Emotion,
    Event,
    Mark,
    Sentence,
    Transcript,
    Viseme,
    Word,
    load_json_line,
)
from mimika.pipeline.api import visemes as sets

from .alphabets import converted, to_polly
from .common import (
    EventBudget,
    check_order,
    emotion_mark_name,
    lines,
    mark_event,
    number,
    read_text,
    run_visemes,
    sort_events,
    time_value,
    words_text,
    write_text_atomic,
)

TYPES = ("sentence", "word", "viseme", "ssml")
MAX_TEXT_BYTES = 4 * 1024 * 1024
"""Polly takes at most 100,000 characters; offsets past this are not used to rebuild the text."""


class _Mark:
    __slots__ = ("byte_end", "byte_start", "kind", "time", "value", "where")

    def __init__(self, kind: str, time: float, value: str, byte_start: int, byte_end: int, where: str):
        self.kind, self.time, self.value = kind, time, value
        self.byte_start, self.byte_end, self.where = byte_start, byte_end, where


def _offset(record: dict, key: str, where: str) -> int:
    if key not in record:
        return -1
    value = number(record[key], where, key)
    if value < 0 or value != int(value):
        raise ConfigError(f"{where}: '{key}' must be a byte offset (a whole number >= 0), got {value:g}")
    return int(value)


def parse_marks(path: Path) -> list[_Mark]:
    marks: list[_Mark] = []
    last: dict[str, float] = {}
    budget = EventBudget(path)
    for line_number, line in enumerate(lines(read_text(path)), 1):
        if not line.strip():
            continue
        where = f"{path}:{line_number}"
        budget.take(where)
        record = load_json_line(line, path, line_number)
        if not isinstance(record, dict):
            raise ConfigError(f"{where}: a speech mark must be a JSON object")
        kind = record.get("type")
        if kind not in TYPES:
            raise ConfigError(f"{where}: unknown speech mark type {kind!r} (known: {', '.join(TYPES)})")
        if "time" not in record:
            raise ConfigError(f"{where}: speech mark has no 'time'")
        time = time_value(record["time"], where, "time", 1000.0)
        value = record.get("value", "")
        if not isinstance(value, str):
            raise ConfigError(f"{where}: 'value' must be a string")
        start, end = _offset(record, "start", where), _offset(record, "end", where)
        if end < start:
            raise ConfigError(f"{where}: byte offset 'end' ({end}) is before 'start' ({start})")
        check_order(time, last.get(kind), where)
        last[kind] = time
        marks.append(_Mark(kind, time, value, start, end, where))
    return marks


def _rebuild_text(marks: list[_Mark]) -> tuple[str, dict[int, tuple[int, int]]]:
    """The input text from the values at their byte offsets, and each word mark's char span."""
    buffer = bytearray()
    placed: dict[int, tuple[int, int]] = {}
    for kind in ("sentence", "word"):
        for i, mark in enumerate(marks):
            if mark.kind != kind or mark.byte_start < 0:
                continue
            raw = mark.value.encode("utf-8")
            if mark.byte_end - mark.byte_start != len(raw) or not raw or mark.byte_end > MAX_TEXT_BYTES:
                continue
            if len(buffer) < mark.byte_end:
                buffer.extend(b" " * (mark.byte_end - len(buffer)))
            here = buffer[mark.byte_start : mark.byte_end]
            if here.strip() and here != raw:
                continue  # the offsets disagree with what is already there: leave it
            buffer[mark.byte_start : mark.byte_end] = raw
            if kind == "word":
                placed[i] = (mark.byte_start, mark.byte_end)
    text = buffer.decode("utf-8", errors="replace")
    spans = {}
    chars, done = 0, 0  # characters in buffer[:done], counted once, left to right
    for i, (start, _end) in sorted(placed.items(), key=lambda item: item[1][0]):
        chars += len(buffer[done:start].decode("utf-8", errors="replace"))
        done = start
        spans[i] = (chars, chars + len(marks[i].value))
    return text, spans


class PollySpeechMarks:
    """Reads and writes Amazon Polly speech marks (`.marks`, `.polly.json`)."""

    name = "polly"
    extensions: tuple[str, ...] = (".marks", ".speechmarks", ".polly.json")
    can_write = True

    def read(self, path: Path) -> Transcript:
        path = Path(path)
        marks = parse_marks(path)
        text, spans = _rebuild_text(marks)
        end_of_all = max((m.time for m in marks), default=0.0)
        visemes = [m for m in marks if m.kind == "viseme"]
        sentences = [m.time for m in marks if m.kind == "sentence"]
        word_marks = [(i, m) for i, m in enumerate(marks) if m.kind == "word"]
        silences = [m.time for m in visemes if m.value == "sil"]
        events: list[Event] = []
        for i, mark in enumerate(visemes):
            end = visemes[i + 1].time if i + 1 < len(visemes) else mark.time
            events.append(_viseme(mark, end))
        for j, (i, mark) in enumerate(word_marks):
            later = [_after(sentences, mark.time), _after(silences, mark.time)]
            if j + 1 < len(word_marks):
                later.append(word_marks[j + 1][1].time)
            end = min((t for t in later if t is not None), default=end_of_all)
            char_start, char_end = spans.get(i, (-1, -1))
            events.append(Word(mark.time, max(end, mark.time), mark.value, char_start, char_end))
        for j, start in enumerate(sentences):
            events.append(Sentence(start, sentences[j + 1] if j + 1 < len(sentences) else end_of_all))
        for mark in marks:
            if mark.kind == "ssml":
                events.append(mark_event(mark.time, mark.value, mark.where))
        return Transcript(
            events=sort_events(events), text=text.rstrip(), alphabet="viseme", timing="recorded",
            duration=end_of_all,
        )  # fmt: skip

    def write(self, transcript: Transcript, path: Path) -> None:
        lines = [json.dumps(m, ensure_ascii=False) for m in polly_marks(transcript)]
        write_text_atomic(Path(path), "\n".join(lines) + "\n")


def _after(times: list[float], time: float) -> float | None:
    """The first of the sorted `times` later than `time`."""
    i = bisect.bisect_right(times, time)
    return times[i] if i < len(times) else None


def _viseme(mark: _Mark, end: float) -> Event:
    return Viseme(mark.time, end, converted(sets.from_polly, mark.value, mark.where))


def _sentence_spans(transcript: Transcript) -> dict[float, tuple[int, int]]:
    """Each sentence's characters: from its first word to the next sentence's first word."""
    starts = sorted({e.start for e in transcript.events if isinstance(e, Sentence)})
    words = sorted(
        (e for e in transcript.events if isinstance(e, Word) and 0 <= e.char_start <= e.char_end),
        key=lambda e: e.start,
    )
    word_starts = [w.start for w in words]
    firsts: list[tuple[float, int]] = []
    for i, start in enumerate(starts):
        limit = starts[i + 1] if i + 1 < len(starts) else float("inf")
        first = bisect.bisect_left(word_starts, start)
        if first < len(words) and words[first].start < limit:
            firsts.append((start, words[first].char_start))
    spans = {}
    for i, (start, char_start) in enumerate(firsts):
        char_end = firsts[i + 1][1] if i + 1 < len(firsts) else len(transcript.text)
        value = transcript.text[char_start:char_end].rstrip()
        if value:
            spans[start] = (char_start, char_start + len(value))
    return spans


def _ms(seconds: float) -> int:
    return round(seconds * 1000.0)


def _located(word: Word, text: str) -> bool:
    return (
        0 <= word.char_start <= word.char_end <= len(text)
        and text[word.char_start : word.char_end] == word.text
    )


def _with_text(transcript: Transcript) -> Transcript:
    """Words need offsets into a text: when none points into `transcript.text`, join them."""
    words = [e for e in transcript.events if isinstance(e, Word)]
    if not words or any(_located(w, transcript.text) for w in words):
        return transcript
    text, placed = words_text(sorted(words, key=lambda w: w.start))
    others = [e for e in transcript.events if not isinstance(e, Word)]
    return dataclasses.replace(transcript, text=text, events=(*others, *placed))


def polly_marks(transcript: Transcript) -> list[dict]:
    """Speech marks in time order; words (and sentences) carry byte offsets into the text."""
    transcript = _with_text(transcript)
    text = transcript.text
    byte_at = [0]  # byte offset of each character, counted once
    for char in text:
        byte_at.append(byte_at[-1] + len(char.encode("utf-8")))
    out: list[tuple[float, int, dict]] = []
    sentence_text = _sentence_spans(transcript)
    for event in transcript.events:
        if isinstance(event, Sentence):
            record: dict = {"time": _ms(event.start), "type": "sentence"}
            span = sentence_text.get(event.start)
            if span is not None:
                record.update(start=byte_at[span[0]], end=byte_at[span[1]])
            record["value"] = text[span[0] : span[1]] if span else ""
            out.append((event.start, 0, record))
        elif isinstance(event, Word):
            record = {"time": _ms(event.start), "type": "word"}
            if _located(event, text):
                record.update(start=byte_at[event.char_start], end=byte_at[event.char_end])
            record["value"] = event.text
            out.append((event.start, 1, record))
        elif isinstance(event, (Mark, Emotion)):
            name = emotion_mark_name(event) if isinstance(event, Emotion) else event.name
            out.append((event.start, 2, {"time": _ms(event.start), "type": "ssml", "value": name}))
    visemes = run_visemes(transcript)
    t = 0.0
    for i, event in enumerate(visemes):
        if event.start > t and i:
            out.append((t, 3, {"time": _ms(t), "type": "viseme", "value": "sil"}))
        out.append(
            (event.start, 3, {"time": _ms(event.start), "type": "viseme", "value": to_polly(event.name)})
        )
        t = max(t, event.end)
    if visemes and not (visemes[-1].name == "sil" and visemes[-1].end == visemes[-1].start):
        out.append((t, 3, {"time": _ms(t), "type": "viseme", "value": "sil"}))
    out.sort(key=lambda item: (item[2]["time"], item[1]))
    return [record for _t, _k, record in out]
