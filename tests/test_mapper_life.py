"""The visemes mapper's face beyond the mouth: emotion ramps, idle life, determinism, memory."""

from __future__ import annotations

import logging

import budgets
import numpy as np
import pytest

from mimika.pipeline.channels import ALL_CHANNELS, EXPRESSIONS, IDLE
from mimika.pipeline.events import AudioChunk, Emotion, Phoneme, Word
from mimika.pipeline.plugins import load_registry
from mimika.plugins.visemes.mapper import VisemeMapper

pytestmark = budgets.RENDER

QUIET = {"blink": False, "gaze": False, "head_motion": False, "breathing": False}
SYMBOLS = [
    "p",
    "b",
    "m",
    "f",
    "v",
    "T",
    "D",
    "t",
    "d",
    "k",
    "g",
    "s",
    "z",
    "S",
    "Z",
    "tS",
    "dZ",
    "n",
    "N",
    "l",
    "r",
    "w",
    "j",
    "h",
    "a",
    "E",
    "I",
    "i:",
    "0",
    "O:",
    "U",
    "u:",
    "V",
    "@",
    "aI",
    "aU",
    "eI",
    "oU",
    "OI",
]


def mapper(**config) -> VisemeMapper:
    return VisemeMapper(VisemeMapper.Config(**config))


def silence(m: VisemeMapper, end: float) -> None:
    m.feed(Phoneme(0.0, end, "_"))


# --- emotions -------------------------------------------------------------------------


def test_emotion_ramps_in_to_its_intensity_and_holds() -> None:
    m = mapper(**QUIET)
    m.feed(Emotion(1.0, "joy", 0.6))
    silence(m, 6.0)
    m.map([], 6.0)
    joy = lambda t: m.track.value("joy", t)  # noqa: E731
    assert joy(0.5) == 0.0 and joy(1.0) == 0.0
    assert joy(1.125) == pytest.approx(0.3, abs=1e-6)  # halfway up the 250 ms ramp
    assert joy(1.25) == pytest.approx(0.6) and joy(5.9) == pytest.approx(0.6)
    assert all(m.track.value(c, 3.0) == 0.0 for c in EXPRESSIONS if c != "joy")


def test_a_new_emotion_crossfades_and_neutral_clears() -> None:
    m = mapper(emotion_ramp=0.2, emotion_release=0.4, **QUIET)
    for e in [Emotion(1.0, "joy", 1.0), Emotion(2.0, "anger", 0.8), Emotion(4.0, "neutral", 1.0)]:
        m.feed(e)
    m.map([], 6.0)
    v = m.track.value
    assert v("joy", 1.1) == pytest.approx(0.5)  # onset 0.2 s
    assert v("joy", 2.2) == pytest.approx(0.5) and v("anger", 2.1) == pytest.approx(0.4)  # release 0.4 s
    assert v("joy", 2.4) == 0.0 and v("anger", 2.5) == pytest.approx(0.8)
    assert v("anger", 4.2) == pytest.approx(0.4) and v("anger", 4.4) == 0.0
    assert all(v(c, 5.0) == 0.0 for c in EXPRESSIONS)


@pytest.mark.parametrize(("alias", "channel"), [("smile", "joy"), ("laughter", "joy"), ("grief", "sadness")])
def test_the_papers_words_are_aliases(alias: str, channel: str) -> None:
    m = mapper(**QUIET)
    m.feed(Emotion(0.5, alias, 0.7))
    m.map([], 2.0)
    assert m.track.value(channel, 1.5) == pytest.approx(0.7)


def test_an_interrupted_ramp_turns_from_where_it_was() -> None:
    m = mapper(**QUIET)
    m.feed(Emotion(1.0, "joy", 1.0))
    m.feed(Emotion(1.1, "sadness", 1.0))  # joy is only 40% in
    m.map([], 3.0)
    v = m.track.value
    assert v("joy", 1.1) == pytest.approx(0.4)
    assert v("joy", 1.2) == pytest.approx(0.24)  # 0.4 falling to 0 over the 250 ms release
    assert v("joy", 1.35) == 0.0 and v("sadness", 1.35) == pytest.approx(1.0)


def test_intensity_is_clipped_and_unknown_names_are_ignored(caplog: pytest.LogCaptureFixture) -> None:
    m = mapper(**QUIET)
    with caplog.at_level(logging.WARNING):
        m.feed(Emotion(0.5, "fear", 7.0))
        m.feed(Emotion(1.0, "euphoria", 1.0))
        m.feed(Emotion(1.5, "euphoria", 1.0))
    m.map([], 2.0)
    assert m.track.value("fear", 1.9) == 1.0
    assert sum("euphoria" in r.getMessage() for r in caplog.records) == 1


def test_marked_text_through_espeak_places_the_emotion_at_its_word() -> None:
    cls = load_registry().get("synthesizer", "espeak").factory
    synth = cls(cls.Config(voice="en-us"))
    items = list(synth.synthesize("Hello there, [surprise 60%] what a lovely day!"))
    synth.close()
    events = [i for i in items if not isinstance(i, AudioChunk)]
    end = max(i.end for i in items if isinstance(i, AudioChunk))
    marker = next(e for e in events if isinstance(e, Emotion))
    word = next(e for e in events if isinstance(e, Word) and e.text == "what")
    assert marker.name == "surprise" and marker.intensity == pytest.approx(0.6)
    assert abs(marker.start - word.start) < 0.2
    m = mapper(**QUIET)
    track = m.map(events, end)
    assert track.value("surprise", marker.start - 0.01) == 0.0
    assert track.value("surprise", marker.start + 0.3) == pytest.approx(0.6)


# --- idle life --------------------------------------------------------------------------


def blinks(track, end: float) -> list[tuple[float, float]]:
    """(start, end) of each stretch where blink > 0.01, sampled at 1 ms."""
    t = np.arange(0.0, end, 0.001)
    closed = np.array([track.value("blink", x) for x in t]) > 0.01
    edges = np.diff(closed.astype(int))
    return list(zip(t[1:][edges == 1], t[1:][edges == -1], strict=False))


def test_blinks_every_two_to_six_seconds_for_150_ms() -> None:
    m = mapper(seed=7)
    silence(m, 120.0)
    m.map([], 120.0)
    found = blinks(m.track, 120.0)
    assert 15 <= len(found) <= 60
    assert all(0.12 <= b - a <= 0.16 for a, b in found)
    for a, b in found:  # every blink closes the eyes fully
        assert max(m.track.value("blink", t) for t in np.arange(a, b, 0.002)) > 0.99
    gaps = np.diff([a for a, _ in found])
    single = gaps[gaps > 0.5]
    assert single.min() >= 2.0 and single.max() <= 6.2
    assert len(single) >= 0.8 * len(gaps)  # double blinks are the exception


def test_each_idle_motion_can_be_turned_off() -> None:
    for off in ("blink", "gaze", "head_motion", "breathing"):
        m = mapper(**{off: False})
        silence(m, 30.0)
        m.map([], 30.0)
        channels = {"blink": ["blink"], "gaze": ["gaze_x", "gaze_y"], "breathing": ["breath"]}.get(
            off, ["head_yaw", "head_pitch", "head_roll"]
        )
        for c in IDLE:
            peak = max(abs(m.track.value(c, t)) for t in np.arange(0, 30, 0.05))
            assert (peak == 0.0) == (c in channels), (off, c, peak)


def test_idle_is_subdued_while_speaking() -> None:
    rng = np.random.default_rng(3)
    m = mapper(seed=1)
    t, events = 0.0, []
    while t < 120.0:  # 10 s of speech, 10 s of silence, alternating
        if int(t // 10) % 2:
            d = float(rng.uniform(0.05, 0.12))
            events.append(Phoneme(t, t + d, SYMBOLS[rng.integers(len(SYMBOLS))]))
        else:
            d = 10.0 - t % 10
            events.append(Phoneme(t, t + d, "_"))
        t += d
    m.map(events, 120.0)
    times = np.arange(0.0, 120.0, 0.05)
    talking = np.array([(int(x // 10) % 2) == 1 and 0.5 < x % 10 < 9.5 for x in times])
    quiet = np.array([(int(x // 10) % 2) == 0 and 0.5 < x % 10 < 9.5 for x in times])
    for channel in ("gaze_x", "head_yaw", "breath"):
        v = np.array([m.track.value(channel, x) for x in times])
        spread = lambda mask, v=v: float(np.sqrt(np.mean((v[mask] - v[mask].mean()) ** 2)))  # noqa: E731
        assert spread(talking) < 0.8 * spread(quiet), channel


# --- determinism and memory ------------------------------------------------------------


def synthetic_speech(seconds: float, seed: int = 0):
    """Phonemes of 40-150 ms with pauses now and then, and an emotion every ~40 s."""
    rng = np.random.default_rng(seed)
    t, n = 0.0, 0
    while t < seconds:
        if rng.random() < 0.05:
            d = float(rng.uniform(0.2, 0.8))
            yield Phoneme(t, t + d, "_")
        else:
            d = float(rng.uniform(0.04, 0.15))
            yield Phoneme(t, t + d, SYMBOLS[rng.integers(len(SYMBOLS))])
        t += d
        n += 1
        if n % 400 == 0:
            yield Emotion(t, ("joy", "anger", "neutral", "fear")[(n // 400) % 4], 0.7)


def snapshot(m: VisemeMapper, end: float) -> np.ndarray:
    return np.array([m.track.sample(t) for t in np.arange(0.0, end, 0.01)])


def test_same_events_and_seed_give_the_same_track() -> None:
    events = list(synthetic_speech(60.0))
    runs = []
    for seed in (5, 5, 6):
        m = mapper(seed=seed)
        m.map(events, 60.0)
        runs.append(snapshot(m, 60.0))
    assert np.array_equal(runs[0], runs[1])
    idle = [ALL_CHANNELS.index(c) for c in IDLE]
    assert not np.array_equal(runs[0][:, idle], runs[2][:, idle])  # another seed, another life
    mouth = [i for i, c in enumerate(ALL_CHANNELS) if c not in IDLE]
    assert np.array_equal(runs[0][:, mouth], runs[2][:, mouth])  # the seed moves idle life only


def test_an_hour_of_talk_keeps_the_track_bounded() -> None:
    m = mapper()
    counts, next_tick, latest = [], 0.0, 0.0
    for event in synthetic_speech(3600.0):
        m.feed(event)
        latest = max(latest, event.end)
        if latest >= next_tick:  # a live loop: advance, read the face just behind, forget
            m.advance(latest)
            m.track.sample(latest - 0.5)
            m.track.forget_before(latest - 5.0)
            counts.append(m.track.key_count())
            next_tick = latest + 0.25
    m.finish(latest)
    m.advance(latest)
    assert latest > 3599.0
    hour_start = max(counts[: len(counts) // 60])  # the first minute
    assert max(counts) <= 1.5 * hour_start
    assert max(counts[-len(counts) // 60 :]) <= 1.5 * hour_start  # the last minute is no bigger
    assert len(m.visemes.segments()) < 20 and len(m._speech) < 10
    assert 0.0 <= m.track.value("sil", latest) <= 1.0


def test_a_live_reader_sees_the_ramp_move() -> None:
    m = mapper(**QUIET)
    m.feed(Emotion(1.0, "joy", 1.0))
    m.advance(1.1)  # the live loop: playback is at 1.1 s, no later event has come yet
    assert m.track.value("joy", 1.1) == pytest.approx(0.4)
    m.advance(1.2)
    assert m.track.value("joy", 1.2) == pytest.approx(0.8)
    m.feed(Emotion(1.2, "neutral", 1.0))
    m.advance(2.0)
    assert m.track.value("joy", 1.325) == pytest.approx(0.4) and m.track.value("joy", 1.5) == 0.0
