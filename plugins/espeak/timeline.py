"""Turn espeak's raw callback events into the pipeline's timed events, on the chunks' sample line.

espeak reports where each phoneme, word, sentence and mark begins (the sample
index from the start of the message); ends are the next thing's start. So each
event is held until what follows it is known, then released in start order:
Phoneme, Word, Mark and Emotion events come sorted by start, a Sentence comes
when it ends. Phonemes tile the audio exactly: a silence "_" fills the start,
zero-length ones are dropped, and the last ends with the last sample.
"""

from __future__ import annotations

import heapq
import itertools
import re
from collections.abc import Iterator

import numpy as np

from mimika.pipeline.api import (
    WORD_PATTERN,
    AudioChunk,
    Emotion,
    EmotionMarker,
    Event,
    Mark,
    MarkedText,
    Phoneme,
    Sentence,
    SsmlText,
    Word,
)

from . import binding

PAUSE = "_"


_SENTENCE_END = re.compile(r"[.!?…][\"')\]]*\s*$")


def word_anchored_markers(text: MarkedText) -> frozenset[int]:
    """Emotion markers that open a sentence after the first: espeak drops an SSML mark there (and
    miscounts the next word's position), so these are placed at the next word's start instead."""
    return frozenset(
        i
        for i, marker in enumerate(text.markers)
        if isinstance(marker, EmotionMarker) and _SENTENCE_END.search(text.text[: marker.position])
    )


def is_pause(symbol: str) -> bool:
    return not symbol or symbol.startswith("_")


class Timeline:
    """Feed it each callback's PCM and events; it yields chunks and finished events."""

    def __init__(self, text: MarkedText, ssml: SsmlText, sample_rate: int, alphabet: str) -> None:
        self.text = text
        self.ssml = ssml
        self.rate = sample_rate
        self.alphabet = alphabet
        self.samples_out = 0
        self._phoneme: tuple[int, str] = (0, PAUSE)
        self._word: tuple[int, int, int] | None = None  # start sample, first and last plain index
        self._spoken: tuple[int, int, int, int] | None = None
        """The last word closed (start, end sample, first, last plain index), held until the
        next word's position is known: espeak speaks "did not" as one word and reports no
        event for "not", so the words between two events share the first one's span."""
        self._sentence: int | None = None
        self._waiting: list[str | tuple[int, int]] = []
        """Marks (names) and words (plain spans) reported, waiting for their first phoneme."""
        self._ready: list[tuple[int, int, Event]] = []
        self._seq = itertools.count()
        self._base = 0
        """Sample where the current espeak message began (a long text is several messages)."""
        self._by_word: list[tuple[int, int]] = []
        """(plain position, marker index) of emotion markers placed by word events, not marks."""

    def begin(self, text: MarkedText, ssml: SsmlText, by_word: frozenset[int] = frozenset()) -> None:
        """The next PCM and events belong to a new message, which speaks `text` as `ssml`;
        the emotion markers in `by_word` were left out of it, to be placed by word events."""
        self._share_spoken(len(self.text.text))  # the held word's text is the last message's
        self.text, self.ssml = text, ssml
        self._base = self.samples_out
        self._by_word = [(text.markers[i].position, i) for i in sorted(by_word)]

    def feed(self, pcm: bytes, raw: list[binding.RawEvent]) -> Iterator[AudioChunk | Event]:
        if pcm:
            samples = np.frombuffer(pcm, dtype=np.int16).astype(np.float32) * np.float32(1.0 / 32768.0)
            chunk = AudioChunk(samples, self.samples_out, self.rate)
            self.samples_out += len(samples)
            yield chunk
        for kind, text_position, length, sample, name in raw:
            self._event(kind, text_position, length, max(self._base + sample, self._phoneme[0]), name)
        yield from self._release()

    def finish(self) -> Iterator[Event]:
        end = max(self.samples_out, self._phoneme[0])
        self._close_phoneme(end)
        self._anchor(end, pause=False)
        self._close_word(end)
        self._share_spoken(len(self.text.text))
        self._start_word_markers(end, None)
        self._close_sentence(end)
        self._phoneme = (end, PAUSE)
        yield from self._release(final=True)

    # ------------------------------------------------------------------------------------
    def _event(self, kind: int, text_position: int, length: int, sample: int, name: str) -> None:
        if kind == binding.EVENT_PHONEME:
            symbol = name or PAUSE
            self._close_phoneme(sample)
            self._phoneme = (sample, symbol)
            self._anchor(sample, pause=is_pause(symbol))
        elif kind == binding.EVENT_WORD:
            span = self._plain_span(text_position, length)
            if span is not None:
                self._waiting.append(span)
        elif kind == binding.EVENT_SENTENCE:
            self._close_sentence(sample)
            self._sentence = sample
        elif kind == binding.EVENT_MARK:
            self._waiting.append(name)

    def _anchor(self, sample: int, pause: bool) -> None:
        """Start waiting words and marks where the next phoneme starts, so they share its boundary.

        espeak reports a word or mark slightly before the audio of its first phoneme
        (a few ms); the phoneme's position is the one the sound follows.
        """
        if pause:
            self._close_word(sample)
        kept: list[str | tuple[int, int]] = []
        for item in self._waiting:
            if isinstance(item, str):
                self._push(sample, self._mark(sample / self.rate, item))
            elif pause:
                kept.append(item)
            elif self._continues(item):
                pass  # espeak reads "1999" as three words, each reported at the number
            else:
                self._close_word(sample)
                self._share_spoken(item[0])
                self._word = (sample, *item)
                self._start_word_markers(sample, item[0])
        self._waiting = kept

    def _continues(self, item: tuple[int, int]) -> bool:
        """Whether a reported word starts inside the text word already open (or just closed,
        at a pause): then it is more of that word's sound, not a word of its own."""
        if self._word is not None:
            return item[0] <= self._word[2]
        if self._spoken is not None and item[0] <= self._spoken[3]:
            start, _, first, last = self._spoken
            self._spoken, self._word = None, (start, first, last)
            return True
        return False

    def _start_word_markers(self, sample: int, first: int | None) -> None:
        """Emotion markers left out of the SSML start with the first word at or after them."""
        while self._by_word and (first is None or self._by_word[0][0] <= first):
            _, index = self._by_word.pop(0)
            self._push(sample, self._mark(sample / self.rate, f"emotion:{index}"))

    def _mark(self, time: float, name: str) -> Event:
        if name.startswith("emotion:") and name[8:].isdigit():
            index = int(name[8:])
            if index < len(self.text.markers):
                marker = self.text.markers[index]
                if isinstance(marker, EmotionMarker):
                    return Emotion(time, marker.name, marker.intensity)
        return Mark(time, name)

    def _plain_span(self, text_position: int, length: int) -> tuple[int, int] | None:
        first = max(0, text_position - 1)
        indices = [i for i in self.ssml.plain_index[first : first + max(1, length)] if i >= 0]
        return (indices[0], indices[-1]) if indices else None

    def _close_phoneme(self, sample: int) -> None:
        start, symbol = self._phoneme
        if sample > start:
            self._push(start, Phoneme(start / self.rate, sample / self.rate, symbol, self.alphabet))

    def _close_word(self, sample: int) -> None:
        if self._word is None:
            return
        start, first, last = self._word
        self._word = None
        self._share_spoken(first)
        self._spoken = (start, max(sample, start), first, last)

    def _share_spoken(self, next_first: int) -> None:
        """Push the held word, with the text's words up to `next_first` (the next reported
        word's position) that espeak spoke with it: each gets a share of the span by its
        length in letters ("did" and "not" of "did not" both show)."""
        if self._spoken is None:
            return
        start, end, first, last = self._spoken
        self._spoken = None
        # the text's words from the reported one's start to the next reported one (the first
        # may run past the reported span: espeak reports "п'ять" as "п")
        until = max(next_first, last + 1)
        tokens = [m.span() for m in WORD_PATTERN.finditer(self.text.text, first, until)]
        if not tokens:  # "%" is a word espeak speaks; a lone space (after "them.") is not
            reported = self.text.text[first : last + 1]
            if not reported.strip():
                return
            tokens = [(first + len(reported) - len(reported.lstrip()), first + len(reported.rstrip()))]
        weights = np.array([b - a for a, b in tokens], float)
        edges = start + np.concatenate([[0.0], np.cumsum(weights)]) / weights.sum() * (end - start)
        for (a, b), t0, t1 in zip(tokens, edges[:-1], edges[1:], strict=True):
            source = (self.text.source_position(a), self.text.source_position(b - 1) + 1)
            self._push(
                int(t0), Word(float(t0) / self.rate, float(t1) / self.rate, self.text.text[a:b], *source)
            )

    def _close_sentence(self, sample: int) -> None:
        if self._sentence is not None and sample > self._sentence:
            self._push(self._sentence, Sentence(self._sentence / self.rate, sample / self.rate), now=True)
        self._sentence = None

    def _push(self, start: int, event: Event, now: bool = False) -> None:
        heapq.heappush(self._ready, (-1 if now else start, next(self._seq), event))

    def _release(self, final: bool = False) -> Iterator[Event]:
        """Events that start before everything still open; nothing later can come before them."""
        horizon = self._phoneme[0]
        if self._word is not None:
            horizon = min(horizon, self._word[0])
        if self._spoken is not None:
            horizon = min(horizon, self._spoken[0])
        ready = self._ready
        while ready and (final or ready[0][0] <= horizon):
            yield heapq.heappop(ready)[2]
