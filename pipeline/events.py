"""Timed events and audio chunks that flow between stages.

Every time is in seconds on the media timeline of the utterance's audio, so the
mapper and animator never need a wall clock. All events are frozen so that a
stage can keep them without copying.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class AudioChunk:
    """Mono float32 samples in [-1, 1]; `start_sample` places them on the timeline."""

    samples: np.ndarray = field(repr=False)
    start_sample: int
    sample_rate: int

    @property
    def start(self) -> float:
        return self.start_sample / self.sample_rate

    @property
    def end_sample(self) -> int:
        return self.start_sample + len(self.samples)

    @property
    def end(self) -> float:
        return self.end_sample / self.sample_rate


@dataclass(frozen=True)
class Phoneme:
    start: float
    end: float
    symbol: str
    alphabet: str = "espeak"


@dataclass(frozen=True)
class Word:
    start: float
    end: float
    text: str
    char_start: int = -1
    """Position of the word in the original marked text (-1 when unknown)."""
    char_end: int = -1
    confidence: float | None = None
    """How sure an aligner is that it found this word's sound, 0 to 1; None where the times
    are exact (a synthesizer's own) or the aligner gives none. A word the aligner could not
    find is still placed, with a low confidence, never dropped."""


@dataclass(frozen=True)
class Sentence:
    start: float
    end: float


@dataclass(frozen=True)
class Mark:
    """A named SSML mark, sounded at `start`."""

    start: float
    name: str

    @property
    def end(self) -> float:
        return self.start


@dataclass(frozen=True)
class Emotion:
    """From `start` on the face shows `name` at `intensity` (0..1) until the next Emotion."""

    start: float
    name: str
    intensity: float = 1.0

    @property
    def end(self) -> float:
        return self.start


@dataclass(frozen=True)
class Viseme:
    """A mouth shape named in the canonical set (see plugins/visemes), already mapped."""

    start: float
    end: float
    name: str


Event = Phoneme | Word | Sentence | Mark | Emotion | Viseme


def shift(event: Event, seconds: float) -> Event:
    """`event` moved `seconds` later (onto a session's timeline, or after a lead-in)."""
    names = {f.name for f in dataclasses.fields(event)}
    changes = {k: getattr(event, k) + seconds for k in ("start", "end") if k in names}
    return dataclasses.replace(event, **changes)


def events_end(events: Iterable[Event]) -> float:
    """When the last of `events` ends (0 for none); marks and emotions end where they start."""
    return max((event.end for event in events), default=0.0)


EVENT_TYPES: dict[str, type] = {
    "phoneme": Phoneme,
    "word": Word,
    "sentence": Sentence,
    "mark": Mark,
    "emotion": Emotion,
    "viseme": Viseme,
}
EVENT_NAMES: dict[type, str] = {cls: name for name, cls in EVENT_TYPES.items()}
