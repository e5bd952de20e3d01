"""The project's transcript format: round trips, and file:line errors for malformed input."""

from __future__ import annotations

import contextlib
import json

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mimika.pipeline.errors import ConfigError
from mimika.pipeline.events import Emotion, Mark, Phoneme, Sentence, Viseme, Word
from mimika.pipeline.transcript import Transcript, read_transcript, write_transcript

times = st.floats(0, 3000, allow_nan=False, allow_infinity=False)  # under the default max_media_seconds
names = st.text(min_size=1, max_size=12)


@st.composite
def spans(draw):
    start = draw(times)
    return start, start + draw(st.floats(0, 10, allow_nan=False))


@st.composite
def events(draw):
    start, end = draw(spans())
    kind = draw(st.sampled_from(["phoneme", "word", "sentence", "mark", "emotion", "viseme"]))
    if kind == "phoneme":
        return Phoneme(start, end, draw(names), draw(st.sampled_from(["espeak", "ipa"])))
    if kind == "word":
        confidence = draw(st.none() | st.floats(0, 1))
        return Word(start, end, draw(names), draw(st.integers(-1, 99)), draw(st.integers(-1, 99)), confidence)
    if kind == "sentence":
        return Sentence(start, end)
    if kind == "mark":
        return Mark(start, draw(names))
    if kind == "emotion":
        return Emotion(start, draw(st.sampled_from(["joy", "anger"])), draw(st.floats(0, 1)))
    return Viseme(start, end, draw(st.sampled_from(["PP", "aa", "sil"])))


@settings(max_examples=60, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(events(), max_size=15), st.text(max_size=30))
def test_write_then_read_gives_the_same_events(tmp_path, items, text):
    path = tmp_path / "t.jsonl"
    original = Transcript(events=tuple(sorted(items, key=lambda e: e.start)), sample_rate=16000, text=text)
    write_transcript(original, path, audio_name="t.wav")
    again = read_transcript(path)
    assert again.events == original.events
    assert again.text == text and again.sample_rate == 16000
    assert again.audio_path == tmp_path / "t.wav"


HEADER = json.dumps({"format": "mimika-transcript", "version": 1, "sample_rate": 22050})


@pytest.mark.parametrize(
    "lines, message",
    [
        ([], "t.jsonl:1: empty file"),
        (['{"format": "other"}'], "t.jsonl:1: first line is not a mimika-transcript header"),
        ([HEADER, "{oops"], "t.jsonl:2: invalid JSON"),
        ([HEADER, '{"type": "phoneme", "start": 0, "end": 1, "symbol": "a"}', '{"type": "grin"}'],
         "t.jsonl:3: unknown event type 'grin'"),
        ([HEADER, '{"type": "mark", "start": -1, "name": "x"}'], "t.jsonl:2: mark event: times must satisfy"),
        ([HEADER, '{"type": "phoneme", "start": 0, "end": 1}'], "t.jsonl:2: phoneme event:"),
        ([HEADER, '{"type": "word", "start": 0, "end": 1, "text": "a", "colour": 1}'],
         "t.jsonl:2: word event has no field 'colour'"),
        ([HEADER, '{"type": "word", "start": "0", "end": 1, "text": "a"}'], "'start' must be a finite number"),
        ([HEADER, '{"type": "word", "start": 0, "end": 1, "text": "a", "confidence": 2}'],
         "t.jsonl:2: word event: 'confidence' must be between 0 and 1"),
        ([HEADER, '{"type": "word", "start": 0, "end": 1, "text": "a", "confidence": "high"}'],
         "'confidence' must be a finite number"),
    ],
)  # fmt: skip
def test_malformed_lines_name_file_and_line(tmp_path, lines, message):
    path = tmp_path / "t.jsonl"
    path.write_text("\n".join(lines))
    with pytest.raises(ConfigError, match=message.replace("(", r"\(")):
        read_transcript(path)


@settings(max_examples=80, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=300))
def test_arbitrary_bytes_never_crash_the_reader(tmp_path, data):
    path = tmp_path / "fuzz.jsonl"
    path.write_bytes(HEADER.encode() + b"\n" + data)
    with contextlib.suppress(ConfigError):
        read_transcript(path)


def test_a_word_without_confidence_writes_no_confidence_field(tmp_path):
    path = tmp_path / "t.jsonl"
    events = (Word(0.0, 0.5, "exact"), Word(0.5, 0.9, "found", 6, 11, 0.25))
    write_transcript(Transcript(events=events, sample_rate=16000), path, audio_name="t.wav")
    lines = [json.loads(line) for line in path.read_text().splitlines()[1:]]
    assert "confidence" not in lines[0] and lines[1]["confidence"] == 0.25
