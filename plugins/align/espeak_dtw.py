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

from mimika.pipeline.api import Event, MarkedText, Phoneme, Word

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
    audio: np.ndarray,
    y: np.ndarray,
    speech: np.ndarray,
    text: MarkedText,
    voice: str,
    enough: float = GOOD_MATCH,
) -> Choice:
    """`text` spoken in the voice's male and female variants (unless the voice names one), the
    one whose spectra match the recording (`audio` at features.RATE, `y` its features) better:
    MFCCs still carry the vocal tract's length, and a match of sexes roughly halves the warp's
    distances. A first variant that scores `enough` is kept without trying the other (a
    caller that only needs the score to pass a threshold asks for that threshold)."""
    y_speech = y[speech]
    best: Choice | None = None
    for name in [voice] if "+" in voice else [voice, voice + FEMALE]:
        ref = speak(text, name, DEFAULT_RATE)
        ref_audio = resample(ref.samples, ref.rate, features.RATE)
        x, x_speech = features.analyze(ref_audio)
        score = match_score(x[x_speech], y_speech)
        if best is None or score > best.score:
            best = Choice(score, name, ref, ref_audio, int(x_speech.sum()))
        if score >= enough:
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
    return warp_reference(ref, ref_audio, audio, y, best.score, speech)


def warp_reference(
    ref: Reference,
    ref_audio: np.ndarray,
    audio: np.ndarray,
    y: np.ndarray,
    score: float,
    speech: np.ndarray | None = None,
) -> Alignment:
    """Move `ref`'s events (both audios at features.RATE; `y` the recording's features,
    `speech` its speech frames) along the DTW warp onto `audio`."""
    pad = int(PAD_SECONDS * features.RATE)
    x = features.mfcc(np.pad(ref_audio, pad))
    w = warp(x, y)
    edges = edge_map(w.path, len(x)) * features.frame_seconds()
    grid = np.arange(len(edges)) * features.frame_seconds()
    end = len(audio) / features.RATE

    def move(t: float) -> float:
        return float(min(end, np.interp(t + PAD_SECONDS, grid, edges)))

    spoken = words_start_at_closures(ref)
    events = [_moved(e, move) for e in spoken]
    if speech is not None:
        events = words_start_at_onsets(events, after_pauses(ref.events), speech)
    events = [
        dataclasses.replace(e, confidence=word_confidence(said, e)) if isinstance(e, Word) else e
        for said, e in zip(spoken, events, strict=True)
    ]
    phonemes = [i for i, e in enumerate(events) if isinstance(e, Phoneme)]
    if phonemes:  # the phonemes tile the recording, as they tiled the reference
        first = events[phonemes[0]]
        assert isinstance(first, Phoneme)
        events[phonemes[0]] = dataclasses.replace(first, start=0.0)
        last = events[phonemes[-1]]
        assert isinstance(last, Phoneme)
        events[phonemes[-1]] = dataclasses.replace(last, end=end)
    return Alignment(tuple(events), score, "espeak+dtw")


STOPS = frozenset({"p", "b", "t", "d", "k", "g", "tS", "dZ", "ts", "dz"})
CLOSURE_BELOW_PEAK_DB = 40.0
MAX_CLOSURE_SECONDS = 0.15


def words_start_at_closures(ref: Reference) -> list[Event]:
    """`ref`'s events, each word that opens with a stop starting where its closure does.

    espeak's event for a stop marks its release, and the silent closure before it ends the
    previous phoneme; a listener (and PocketSphinx, and a human annotator) hears the word
    begin with that silence. Warped as they are, such words started 40-80 ms late on the
    human clips (tools/bench_align.py)."""
    words = [e for e in ref.events if isinstance(e, Word)]
    openers = {round(e.start, 6): e.symbol for e in ref.events if isinstance(e, Phoneme)}
    if not words:
        return list(ref.events)
    hop = max(1, ref.rate // 200)
    power = np.convolve(ref.samples.astype(np.float64) ** 2, np.ones(hop) / hop, "same")
    db = 10 * np.log10(power + 1e-12)
    quiet = db < np.percentile(db, 99) - CLOSURE_BELOW_PEAK_DB
    moved: dict[int, float] = {}
    for word in words:
        symbol = openers.get(round(word.start, 6), "")
        if symbol.strip("'\",:") not in STOPS:
            continue
        at = int(word.start * ref.rate) - hop  # the closure ends just before the release
        earliest = max(0, int((word.start - MAX_CLOSURE_SECONDS) * ref.rate))
        if at <= earliest or not quiet[at]:
            continue
        start = at
        while start > earliest and quiet[start - 1]:
            start -= 1
        if start == earliest:  # silence that long is a pause (or the start), not a closure
            continue
        moved[id(word)] = start / ref.rate
    out: list[Event] = []
    for event in ref.events:
        if isinstance(event, Word) and id(event) in moved:
            event = dataclasses.replace(event, start=moved[id(event)])
        out.append(event)
    next_start = float("inf")  # a word ends where the next one now starts, at the latest
    for i in reversed(range(len(out))):
        event = out[i]
        if isinstance(event, Word):
            if event.end > next_start >= event.start:
                out[i] = dataclasses.replace(event, end=next_start)
            next_start = min(next_start, event.start)
    return out


PAUSE_SECONDS = 0.04
ONSET_SEARCH_SECONDS = 0.08


def after_pauses(events: tuple[Event, ...]) -> set[int]:
    """Indexes of the words that open the speech or follow PAUSE_SECONDS of pause."""
    sounds = sorted(
        (e for e in events if isinstance(e, Phoneme) and e.symbol.strip("_:")), key=lambda p: p.start
    )
    words = sorted((e.start, i) for i, e in enumerate(events) if isinstance(e, Word))
    out: set[int] = set()
    k, spoken_until = 0, None  # the latest end of a sound that starts before the word
    for start, i in words:
        while k < len(sounds) and sounds[k].start < start - 1e-6:
            spoken_until = sounds[k].end if spoken_until is None else max(spoken_until, sounds[k].end)
            k += 1
        if spoken_until is None or start - spoken_until >= PAUSE_SECONDS:
            out.add(i)
    return out


def words_start_at_onsets(events: list[Event], openers: set[int], speech: np.ndarray) -> list[Event]:
    """Each word of `openers` (indexes into `events`) moved to the recording's speech onset
    nearest where the warp put it, within ONSET_SEARCH_SECONDS: after a pause the sound's
    start is plain in the energy, which the warp, matching spectra, places only roughly (a
    slow rise, a breath). No onset that near, and the word stays."""
    hop = features.frame_seconds()
    rises = np.flatnonzero(speech[1:] & ~speech[:-1]) + 1  # first frames of speech
    out = list(events)
    for i in openers:
        word = out[i]
        if not isinstance(word, Word) or rises.size == 0:
            continue
        nearest = rises[np.argmin(np.abs(rises * hop - word.start))] * hop
        if abs(nearest - word.start) <= ONSET_SEARCH_SECONDS and nearest < word.end:
            out[i] = dataclasses.replace(word, start=float(nearest))
    return out


FOUND_STRETCH = 0.25
"""A word the warp gives at least this share of its reference's length is found (spoken
fast, a function word reaches 0.33 on the human clips); a shorter one is less certain, and
one squeezed to nothing has confidence 0."""


def word_confidence(said: Event, placed: Word) -> float:
    """From how far the warp squeezed the word: the reference speaks at the recording's rate,
    so a word whose sound is there keeps roughly its length; one the warp cannot find in the
    recording is squeezed between its neighbours."""
    expected = max(1e-3, said.end - said.start) if isinstance(said, Word) else 1e-3
    return round(float(np.clip((placed.end - placed.start) / expected / FOUND_STRETCH, 0.0, 1.0)), 3)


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
