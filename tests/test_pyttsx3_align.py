"""The timing estimate on audio whose structure is known (no engine needed)."""

from __future__ import annotations

import itertools

import numpy as np

from mimika.plugins.pyttsx3_tts.align import align, is_vowel, typical_duration

RATE = 22050


def tone(seconds: float, amplitude: float = 0.3) -> np.ndarray:
    t = np.arange(round(seconds * RATE)) / RATE
    return (amplitude * np.sin(2 * np.pi * 140 * t)).astype(np.float32)


def silence(seconds: float) -> np.ndarray:
    return np.zeros(round(seconds * RATE), dtype=np.float32)


def test_clauses_take_the_speech_between_the_audios_pauses() -> None:
    audio = np.concatenate([silence(0.1), tone(0.5), silence(0.3), tone(0.9), silence(0.2)])
    words = [["h", "@", "l", "'oU"], ["D", "'e@"], ["h", "'aU"], ["A@"], ["j", "u:"]]
    segments, spans = align(audio, RATE, words, breaks_after={1})
    assert segments[0].start == 0 and segments[-1].end == len(audio)
    assert all(a.end == b.start for a, b in itertools.pairwise(segments))
    # the second clause ("how are you") starts where the sound comes back, not where a spread says
    assert abs(spans[2][0] - round(0.9 * RATE)) <= 0.01 * RATE
    assert abs(spans[1][1] - round(0.6 * RATE)) <= 0.01 * RATE
    assert abs(spans[-1][1] - round(1.8 * RATE)) <= 0.01 * RATE
    pause = [s for s in segments if s.symbol == "_" and s.start >= spans[1][1] and s.end <= spans[2][0]]
    assert sum(s.end - s.start for s in pause) >= 0.28 * RATE


def test_vowels_snap_to_where_the_level_rises() -> None:
    # a quiet consonant then a loud vowel: the boundary should land on the jump in level
    audio = np.concatenate([silence(0.05), tone(0.08, 0.02), tone(0.25, 0.4), silence(0.1)])
    segments, _ = align(audio, RATE, [["s", "'a"]], breaks_after=set())
    vowel = next(s for s in segments if is_vowel(s.symbol))
    assert abs(vowel.start - round(0.13 * RATE)) <= 0.012 * RATE


def test_silent_or_empty_input_is_one_pause() -> None:
    segments, spans = align(silence(0.5), RATE, [["h", "a"]], set())
    assert [(s.start, s.end, s.symbol) for s in segments] == [(0, round(0.5 * RATE), "_")]
    assert spans == [(0, 0)]


def test_typical_durations_rank_phoneme_classes() -> None:
    assert typical_duration("'aI") > typical_duration("a") > typical_duration("@") > 0
    assert typical_duration("s") > typical_duration("t") > 0
    assert typical_duration("ˈiː") > typical_duration("ə")
