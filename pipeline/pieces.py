"""What a synthesizer without SSML of its own needs to honour marked text: pieces and word anchors.

An engine that speaks plain text (pyttsx3, Piper) is given one piece at a time: a
sentence, cut also where a <break> stands (the silence goes between pieces) and where
a <prosody rate> span begins or ends (a piece has one speed). Markers it cannot
speak become events at the start of the word that follows them. Word events must
name every word of the text, even where the engine's phonemizer reads one word as
several ("42" is "forty two"): `match_word_groups` gives each word its groups.
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Callable, Iterator, Sequence

import numpy as np

from .capabilities import Aligner
from .events import AudioChunk, Emotion, Event, Mark, Phoneme, Sentence, Word
from .text import Break, EmotionMarker, MarkedText, Marker, NamedMark

WORD_PATTERN = re.compile(r"\w+(?:['’-]\w+)*")
"""A word of the text as word events name it."""
_SENTENCE_END = re.compile(r"[.!?…]+[\"')\]]*\s+|\n\s*")
MAX_PIECE_CHARS = 1000
"""A run-on "sentence" is cut at spaces into pieces of at most this many characters."""
CHUNK_SAMPLES = 2048

SpokenPiece = tuple[np.ndarray, list[Event], list[tuple[int, Word]]]
"""A piece's float32 speech, its events, and its words each with its plain-text start."""
SpeakPiece = Callable[[int, int, int], SpokenPiece]
"""Speaks plain text [start, end) whose first sample will be the given one."""


def stream_pieces(
    text: MarkedText, speak: SpeakPiece, sample_rate: int, alphabet: str, rate_spans: bool = False
) -> Iterator[AudioChunk | Event]:
    """The whole text as chunks and events, spoken piece by piece (so the first sentence sounds
    while the rest waits); breaks become silence, markers events at their words."""
    offset = 0
    rate = sample_rate
    pending = sorted(text.markers, key=lambda m: m.position)  # stable: source order at one position
    pieces = speech_pieces(text, rate_spans)
    for number, (start, end) in enumerate(pieces):
        final = number == len(pieces) - 1
        here = [m for m in pending if m.position < end or final]
        pending = pending[len(here) :]
        lead, tail = break_seconds(here, start)
        silence_before = np.zeros(round(lead * rate), dtype=np.float32)
        speech_offset = offset + len(silence_before)
        speech = np.zeros(0, dtype=np.float32)
        events: list[Event] = []
        words: list[tuple[int, Word]] = []
        if WORD_PATTERN.search(text.text[start:end]):
            speech, events, words = speak(start, end, speech_offset)
        marks = [m for m in here if not isinstance(m, Break)]
        if not final:  # a mark after this piece's last word belongs to the next piece's first
            last_word = words[-1][0] if words else -1
            carried: list[Marker] = [m for m in marks if m.position > last_word]
            pending = carried + pending
            marks = [m for m in marks if m.position <= last_word]
        speech_end = speech_offset + len(speech)
        events += marker_events(marks, words, speech_end / rate)
        silence_after = np.zeros(round(tail * rate), dtype=np.float32)
        if len(silence_before):
            events.append(Phoneme(offset / rate, speech_offset / rate, "_", alphabet))
        if len(silence_after):
            events.append(Phoneme(speech_end / rate, (speech_end + len(silence_after)) / rate, "_", alphabet))
        audio = np.concatenate([silence_before, speech.astype(np.float32, copy=False), silence_after])
        for i in range(0, len(audio), CHUNK_SAMPLES):
            yield AudioChunk(audio[i : i + CHUNK_SAMPLES], offset + i, rate)
        if len(speech):
            events.append(Sentence(speech_offset / rate, speech_end / rate))
        yield from sorted(events, key=lambda e: (isinstance(e, Sentence), e.start))
        offset += len(audio)


def aligned_piece(
    aligner: Aligner,
    voice: str,
    alphabet: str,
    text: MarkedText,
    piece: tuple[int, int],
    audio: np.ndarray,
    rate: int,
    offset: int,
) -> tuple[list[Event], list[tuple[int, Word]]]:
    """The phonemes and words of the `piece` of `text` that `audio` (float32, its first sample at
    `offset`) speaks, found by `aligner`: for an engine that reports no times of its own."""
    start, end = piece
    found = aligner(audio, rate, MarkedText.plain(text.text[start:end]), voice)
    shift = offset / rate
    events: list[Event] = []
    words: list[tuple[int, Word]] = []
    for event in found.events:
        if isinstance(event, Phoneme):
            events.append(Phoneme(event.start + shift, event.end + shift, event.symbol, alphabet))
        elif isinstance(event, Word) and event.char_start >= 0:
            first, last = start + event.char_start, start + event.char_end - 1
            word = Word(
                event.start + shift,
                event.end + shift,
                event.text,
                text.source_position(first),
                text.source_position(last) + 1,
            )
            words.append((first, word))
            events.append(word)
    return events, words


def speech_pieces(text: MarkedText, rate_spans: bool = False) -> list[tuple[int, int]]:
    """(start, end) plain-text ranges, one sentence each, also cut wherever a break stands (and
    where a <prosody rate> span starts or ends, with `rate_spans`)."""
    cuts = {0, len(text.text)}
    cuts.update(m.end() for m in _SENTENCE_END.finditer(text.text))
    cuts.update(m.position for m in text.markers if isinstance(m, Break))
    if rate_spans:
        for span in text.spans:
            if span.tag == "prosody" and "rate" in dict(span.attributes):
                cuts.update((span.start, span.end))
    edges = sorted(cuts)
    limited: list[int] = [0]
    for edge in edges[1:]:
        while edge - limited[-1] > MAX_PIECE_CHARS:
            space = text.text.rfind(" ", limited[-1] + 1, limited[-1] + MAX_PIECE_CHARS)
            limited.append(space + 1 if space > limited[-1] else limited[-1] + MAX_PIECE_CHARS)
        limited.append(edge)
    return [(a, b) for a, b in itertools.pairwise(limited) if b > a] or [(0, len(text.text))]


def break_seconds(markers: Sequence[Marker], start: int) -> tuple[float, float]:
    """Silence before and after a piece that starts at `start`: a break stands where a piece
    starts (pieces are cut there), or after the text's last piece."""
    lead = sum(m.seconds for m in markers if isinstance(m, Break) and m.position <= start)
    tail = sum(m.seconds for m in markers if isinstance(m, Break) and m.position > start)
    return lead, tail


def marker_events(markers: Sequence[Marker], words: Sequence[tuple[int, Word]], end: float) -> list[Event]:
    """Emotion and Mark events at the start of the first word at or after each marker; after the
    last word, at its end (or at `end`, seconds, where the piece has no word). `words` pairs each
    Word with its plain-text start."""
    out: list[Event] = []
    for marker in markers:
        if isinstance(marker, Break):
            continue
        following = [w for plain, w in words if plain >= marker.position]
        when = following[0].start if following else (words[-1][1].end if words else end)
        if isinstance(marker, EmotionMarker):
            out.append(Emotion(when, marker.name, marker.intensity))
        elif isinstance(marker, NamedMark):
            out.append(Mark(when, marker.name))
    return out


def match_word_groups(
    groups: Sequence[str], words: Sequence[str], phonemize: Callable[[str], Sequence[str]]
) -> list[list[int]] | None:
    """Which of the phonemizer's word `groups` each text word spoke, as lists of group indices.

    One group a word is the rule; where the counts differ (numbers, abbreviations), each
    word is phonemized alone to count its groups. None where even that does not add up.
    """
    if len(groups) == len(words):
        return [[i] for i in range(len(words))]
    counts = [len(phonemize(w)) for w in words]
    if sum(counts) != len(groups):
        return None
    edges = [0, *itertools.accumulate(counts)]
    return [list(range(a, b)) for a, b in itertools.pairwise(edges)]
