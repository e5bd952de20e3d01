"""Forced alignment by synthesis and warping (the method of aeneas), for every espeak voice.

espeak speaks the text at about the recording's rate (its speech length measured against a
first synthesis); DTW matches the two recordings' MFCC frames; every reference event time
then moves along that warp onto the recording. The confidence compares the matched frames'
warp's cost with that of the reference played backwards (see `match_score`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from mimika.pipeline.api import Event, MarkedText, Phoneme

from . import dtw, features
from .decode import resample
from .dtw import edge_map, warp
from .reference import DEFAULT_RATE, Reference, speak

MIN_RATE, MAX_RATE = 80, 450
FEMALE = "+f2"
GOOD_MATCH = 0.35
"""A first reference that scores this well is kept without trying the other sex (saves a
synthesis; matching sexes score 0.4-0.75 on espeak speech, mismatched ones 0.15-0.35)."""
RATE_SLACK = 0.03
"""A reference within 3% of the recording's speech length is warped as it is (DTW absorbs
that much); a longer or shorter one is spoken again at the matching rate."""
PAD_SECONDS = 0.25
"""Silence added around the reference, so a recording's leading and trailing pauses have
silence to match (espeak starts speaking at once)."""


@dataclass(frozen=True)
class Alignment:
    events: tuple[Event, ...]
    confidence: float
    method: str


@dataclass(frozen=True)
class Choice:
    score: float
    """`match_score` of this reference against the recording."""
    voice: str
    ref: Reference
    audio: np.ndarray
    """The reference at features.RATE."""
    speech: int
    """How many of its frames are speech."""


def choose_reference(
    audio: np.ndarray, y: np.ndarray, speech: np.ndarray, text: MarkedText, voice: str
) -> Choice:
    """`text` spoken in the voice's male and female variants (unless the voice names one), the
    one whose spectra match the recording (`audio` at features.RATE, `y` its features) better:
    MFCCs still carry the vocal tract's length, and a match of sexes roughly halves the warp's
    distances."""
    y_speech = y[speech]
    best: Choice | None = None
    for name in [voice] if "+" in voice else [voice, voice + FEMALE]:
        ref = speak(text, name, DEFAULT_RATE)
        ref_audio = resample(ref.samples, ref.rate, features.RATE)
        x, x_speech = features.analyze(ref_audio)
        score = match_score(x[x_speech], y_speech)
        if best is None or score > best.score:
            best = Choice(score, name, ref, ref_audio, int(x_speech.sum()))
        if score >= GOOD_MATCH:
            break
    assert best is not None
    return best


def align_espeak(samples: np.ndarray, rate: int, text: MarkedText, voice: str) -> Alignment:
    """`samples` at `rate` Hz, said as `text` in espeak's `voice`: its events on the recording.
    The reference's voice is chosen by `choose_reference`, then spoken again at the rate that
    makes its speech as long as the recording's."""
    audio = resample(samples, rate, features.RATE)
    y, speech = features.analyze(audio)
    best = choose_reference(audio, y, speech, text, voice)
    ref, ref_audio = best.ref, best.audio
    ratio = best.speech / max(1, int(speech.sum()))
    wpm = int(np.clip(round(DEFAULT_RATE * ratio), MIN_RATE, MAX_RATE))
    if abs(ratio - 1.0) > RATE_SLACK:
        ref = speak(text, best.voice, wpm)
        ref_audio = resample(ref.samples, ref.rate, features.RATE)
    return warp_reference(ref, ref_audio, audio, y, best.score)


def warp_reference(
    ref: Reference, ref_audio: np.ndarray, audio: np.ndarray, y: np.ndarray, score: float
) -> Alignment:
    """Move `ref`'s events (both audios at features.RATE; `y` the recording's features) along
    the DTW warp onto `audio`."""
    pad = int(PAD_SECONDS * features.RATE)
    x = features.mfcc(np.pad(ref_audio, pad))
    w = warp(x, y)
    edges = edge_map(w.path, len(x)) * features.frame_seconds()
    grid = np.arange(len(edges)) * features.frame_seconds()
    end = len(audio) / features.RATE

    def move(t: float) -> float:
        return float(min(end, np.interp(t + PAD_SECONDS, grid, edges)))

    events = [_moved(e, move) for e in ref.events]
    phonemes = [i for i, e in enumerate(events) if isinstance(e, Phoneme)]
    if phonemes:  # the phonemes tile the recording, as they tiled the reference
        first = events[phonemes[0]]
        assert isinstance(first, Phoneme)
        events[phonemes[0]] = dataclasses.replace(first, start=0.0)
        last = events[phonemes[-1]]
        assert isinstance(last, Phoneme)
        events[phonemes[-1]] = dataclasses.replace(last, end=end)
    return Alignment(tuple(events), score, "espeak+dtw")


def _moved(event: Event, move) -> Event:
    changes = {"start": move(event.start)}
    if hasattr(event, "end") and "end" in {f.name for f in dataclasses.fields(event)}:
        changes["end"] = max(changes["start"], move(event.end))
    return dataclasses.replace(event, **changes)


def match_score(x: np.ndarray, y: np.ndarray) -> float:
    """How much better `x` warps onto `y` than `x` played backwards does, at 20 ms frames:
    1 - cost / cost reversed. The reversed reference has the same sounds in the wrong order,
    so it is what a text that does not match looks like; near 0 means no match."""
    if min(len(x), len(y)) < 2 * dtw.FACTOR:
        return 0.0
    xc, yc = dtw.pool(dtw.pool(x)), dtw.pool(dtw.pool(y))
    return float(1.0 - dtw.warp(xc, yc).mean_cost / max(dtw.warp(xc[::-1], yc).mean_cost, 1e-9))
