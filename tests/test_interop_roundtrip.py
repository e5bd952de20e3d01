"""Round trips: what a writer writes, its reader reads back as the same events, for every
transcription the format can hold (hypothesis builds them), and for the sample files."""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mimika.pipeline import visemes as sets
from mimika.pipeline.emotions import EMOTIONS, canonical_emotion
from mimika.pipeline.events import Emotion, Mark, Phoneme, Viseme, Word
from mimika.pipeline.transcript import Transcript
from mimika.plugins.interop import builtin_formats
from mimika.plugins.interop.common import words_text

DATA = Path(__file__).parent / "data" / "interop"
FORMATS = builtin_formats()
examples = settings(max_examples=40, deadline=None)


def roundtrip(fmt: str, transcript: Transcript, suffix: str | None = None) -> Transcript:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / ("out" + (suffix or FORMATS[fmt].extensions[0]))
        FORMATS[fmt].write(transcript, path)
        return FORMATS[fmt].read(path)


def key(event) -> tuple:
    return (event.start, type(event).__name__, repr(event))


def same_events(a, b) -> bool:
    return sorted(a, key=key) == sorted(b, key=key)


@st.composite
def tiling(draw, names, min_size=1, max_size=12, distinct_neighbours=False):
    """Contiguous spans from 0 on a 1 ms grid: [(start, end, name)]."""
    count = draw(st.integers(min_size, max_size))
    spans, t = [], 0
    for _ in range(count):
        length = draw(st.integers(1, 400))
        choices = [n for n in names if not (distinct_neighbours and spans and spans[-1][2] == n)]
        spans.append((t / 1000, (t + length) / 1000, draw(st.sampled_from(choices))))
        t += length
    return spans


RHUBARB_VISEMES = [sets.from_rhubarb(s) for s in sets.RHUBARB_SHAPES]


@pytest.mark.parametrize("fmt", ["rhubarb-json", "rhubarb-xml", "rhubarb-tsv"])
@examples
@given(spans=tiling(RHUBARB_VISEMES, distinct_neighbours=True))
def test_rhubarb_roundtrip(fmt, spans):
    events = tuple(Viseme(s, e, n) for s, e, n in spans)
    end = spans[-1][1]
    back = roundtrip(fmt, Transcript(events=events, duration=end))
    expected = list(events) + ([Viseme(end, end, "sil")] if fmt == "rhubarb-tsv" else [])
    assert list(back.events) == expected
    assert back.end_time() == end


AZURE_VISEMES = sorted(n for n in sets.CANONICAL if sets.from_azure(sets.to_azure(n)) == n)


@examples
@given(spans=tiling(AZURE_VISEMES))
def test_azure_roundtrip(spans):
    end = spans[-1][1]
    events = (*(Viseme(s, e, n) for s, e, n in spans), Viseme(end, end, "sil"))
    back = roundtrip("azure-visemes", Transcript(events=events, duration=end))
    assert list(back.events) == list(events)


POLLY_VISEMES = sorted(set(sets.POLLY.values()) - {"sil"})
mark_names = (
    st.text(st.sampled_from("abcxyz-_019 "), min_size=1, max_size=12)
    .map(str.strip)
    .filter(lambda s: s and canonical_emotion(s) is None)
)
emotions = st.builds(
    lambda start, name, percent: Emotion(start / 1000, name, percent / 100),
    st.integers(0, 3000), st.sampled_from(EMOTIONS), st.integers(0, 100),
)  # fmt: skip


@examples
@given(
    spans=tiling(POLLY_VISEMES),
    marks=st.lists(st.builds(lambda t, n: Mark(t / 1000, n), st.integers(0, 3000), mark_names), max_size=4),
    feelings=st.lists(emotions, max_size=3),
)
def test_polly_roundtrip(spans, marks, feelings):
    end = spans[-1][1]
    visemes = [Viseme(s, e, n) for s, e, n in spans] + [Viseme(end, end, "sil")]
    events = tuple(visemes + marks + feelings)
    back = roundtrip("polly", Transcript(events=events))
    assert same_events(back.events, events)


ARPABET = [
    "AA1",
    "AE0",
    "B",
    "CH",
    "D",
    "DH",
    "EH2",
    "ER0",
    "F",
    "HH",
    "IY1",
    "K",
    "L",
    "M",
    "N",
    "OW1",
    "S",
    "UW0",
]
WORDS = ["hello", "world", 'say "cheese"', "naïve", "x"]


@st.composite
def spaced(draw, labels, max_size=8):
    """Non-overlapping spans in order, any float times, with gaps: [(start, end, label)]."""
    cuts = sorted(
        draw(st.lists(st.floats(0, 30, allow_nan=False), min_size=2, max_size=2 * max_size, unique=True))
    )
    spans = []
    for i in range(0, len(cuts) - 1, 2):
        spans.append((cuts[i], cuts[i + 1], draw(st.sampled_from(labels))))
    return spans


@examples
@given(
    phones=spaced(ARPABET),
    words=spaced(WORDS, max_size=4),
    visemes=spaced(list(sets.CANONICAL), max_size=4),
    marks=st.lists(st.builds(lambda t, n: Mark(t, n), st.floats(0, 30), mark_names), max_size=3),
    feelings=st.lists(emotions, max_size=3),
)
def test_textgrid_roundtrip(phones, words, visemes, marks, feelings):
    phone_events = [Phoneme(s, e, p, "arpabet") for s, e, p in phones]
    phone_events[0] = Phoneme(phone_events[0].start, phone_events[0].end, "AA1", "arpabet")  # clearly ARPAbet
    text, word_events = words_text([Word(s, e, w) for s, e, w in words])
    events = tuple(phone_events + word_events + [Viseme(*v) for v in visemes] + marks + feelings)
    end = max(e.end for e in events if hasattr(e, "end")) + 0.5
    back = roundtrip("textgrid", Transcript(events=events, duration=end, text=text, alphabet="arpabet"))
    assert same_events(back.events, events)
    assert back.text == text and back.alphabet == "arpabet" and back.duration == end


SAMPA = ["a", "b", "o~", "Z", "u", "R", "@U", "tS", "E", "i:"]


@examples
@given(spans=tiling(SAMPA), gaps=st.lists(st.booleans(), min_size=12, max_size=12))
def test_mbrola_roundtrip(spans, gaps):
    events = tuple(
        Phoneme(s, e, n, "x-sampa") for (s, e, n), gap in zip(spans, gaps, strict=False) if not gap
    ) or (Phoneme(*spans[0], "x-sampa"),)
    end = spans[-1][1]
    back = roundtrip("mbrola", Transcript(events=events, duration=end, alphabet="x-sampa"))
    assert list(back.events) == list(events)
    assert back.duration == end


@pytest.mark.parametrize(
    ("fmt", "name"),
    [
        ("rhubarb-json", "hello.json"),
        ("rhubarb-tsv", "hello.tsv"),
        ("rhubarb-xml", "hello.xml"),
        ("polly", "mary.marks"),
        ("polly", "mary_ssml.marks"),
        ("azure-visemes", "hello.azure.json"),
        ("textgrid", "hello_mfa.TextGrid"),
        ("mbrola", "bonjour.pho"),
    ],
)
def test_samples_survive_write_then_read(fmt, name):
    first = FORMATS[fmt].read(DATA / name)
    if fmt == "azure-visemes":  # canonical nn is written as Azure's 19 (d, t, n), read back as DD
        first = Transcript(
            events=tuple(
                Viseme(e.start, e.end, sets.from_azure(sets.to_azure(e.name))) for e in first.events
            ),
            duration=first.duration,
        )
    back = roundtrip(fmt, first)
    assert same_events(back.events, first.events)
    assert back.end_time() == pytest.approx(first.end_time())
    assert back.text.strip() == first.text.strip()
