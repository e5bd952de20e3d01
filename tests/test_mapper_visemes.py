"""The visemes mapper's mouth: closure, every shape shown, anticipation, streaming."""

from __future__ import annotations

import numpy as np
import pydantic
import pytest

from mimika.pipeline import visemes as sets
from mimika.pipeline.channels import VISEMES
from mimika.pipeline.events import AudioChunk, Event, Phoneme, Viseme
from mimika.pipeline.plugins import load_registry
from mimika.plugins.visemes.mapper import VisemeMapper

ENGLISH = (
    "Good morning everybody. Before we begin, I would like to thank all of you for coming here today; "
    "it is wonderful to see so many familiar faces. My brother Bob moved five big boxes of vivid paintings "
    "from the basement, and nobody believed him when he said that it only took him a few minutes."
)
UKRAINIAN = (
    "Доброго ранку всім. Перш ніж почати, я хочу подякувати вам за те, що ви прийшли сьогодні; "
    "чудово бачити так багато знайомих облич. Мій брат переніс п'ять великих коробок з картинами."
)
QUIET = {"blink": False, "gaze": False, "head_motion": False, "breathing": False}


def mapper(**config) -> VisemeMapper:
    cls = load_registry().get("mapper", "visemes").factory
    return cls(cls.Config(**config))


def speak(text: str, voice: str = "en-us", **synth) -> tuple[list[Event], float]:
    cls = load_registry().get("synthesizer", "espeak").factory
    s = cls(cls.Config(voice=voice, **synth))
    events, end = [], 0.0
    for item in s.synthesize(text):
        if isinstance(item, AudioChunk):
            end = max(end, item.end)
        else:
            events.append(item)
    s.close()
    return events, end


@pytest.fixture(scope="module")
def english() -> tuple[list[Event], float]:
    return speak(ENGLISH)


def viseme_matrix(track, times: np.ndarray) -> np.ndarray:
    idx = [track.index[v] for v in VISEMES]
    return np.array([track.sample(t)[idx] for t in times])


def changes_per_second(track, events: list[Event]) -> float:
    """Changes of the argmax viseme, sampled at 100 Hz, per second of the span from the first
    to the last sounding phoneme (pauses inside the span count as time)."""
    sounding = [
        e for e in events if isinstance(e, Phoneme) and sets.phoneme_to_viseme(e.symbol, e.alphabet) != "sil"
    ]
    start, end = sounding[0].start, sounding[-1].end
    winners = viseme_matrix(track, np.arange(start, end, 0.01)).argmax(axis=1)
    return float(np.count_nonzero(np.diff(winners))) / (end - start)


def test_registered_with_a_strict_config() -> None:
    assert load_registry().get("mapper", "visemes").factory is VisemeMapper
    with pytest.raises(pydantic.ValidationError, match="coarticulaton"):
        VisemeMapper.Config(coarticulaton="linear")
    with pytest.raises(pydantic.ValidationError, match="blink_interval"):
        VisemeMapper.Config(blink_interval=(5.0, 2.0))
    with pytest.raises(pydantic.ValidationError):
        VisemeMapper.Config(coarticulation="cubic")


@pytest.mark.parametrize("mode", ["dominance", "linear"])
def test_bilabials_and_labiodentals_close_whatever_their_neighbours(mode: str, english) -> None:
    events, end = english
    # real speech, plus a 30 ms /p/ and /f/ squeezed between strongly dominant vowels
    squeezed = [
        Phoneme(0.0, 0.3, "_"),
        Phoneme(0.3, 0.5, "u:"),
        Phoneme(0.5, 0.53, "p"),
        Phoneme(0.53, 0.73, "u:"),
    ]
    squeezed += [
        Phoneme(0.73, 0.9, "O:"),
        Phoneme(0.9, 0.93, "f"),
        Phoneme(0.93, 1.1, "i:"),
        Phoneme(1.1, 1.4, "_"),
    ]
    for evs, stop in ((events, end), (squeezed, 1.5)):
        m = mapper(coarticulation=mode, **QUIET)
        track = m.map(evs, stop)
        lips = [e for e in evs if isinstance(e, Phoneme) and sets.phoneme_to_viseme(e.symbol) in ("PP", "FF")]
        assert len(lips) >= 2
        for e in lips:
            name = sets.phoneme_to_viseme(e.symbol)
            centre = 0.5 * (e.start + e.end) - m.config.lead
            assert track.value(name, centre) >= 0.95, (mode, e, track.value(name, centre))


@pytest.mark.parametrize("mode", ["dominance", "linear"])
@pytest.mark.parametrize("language", ["en-us", "uk"])
def test_continuous_speech_shows_every_shape(mode: str, language: str, english) -> None:
    """No shape is merged away: the argmax changes about as often as the phonemes do
    (the old 0.14 s hold kept it under 8 a second and lost half the shapes)."""
    events, end = english if language == "en-us" else speak(UKRAINIAN, "uk")
    rate = changes_per_second(mapper(coarticulation=mode, **QUIET).map(events, end), events)
    sounding = [e for e in events if isinstance(e, Phoneme) and sets.phoneme_to_viseme(e.symbol) != "sil"]
    phonemes = len(sounding) / (sounding[-1].end - sounding[0].start)
    print(f"{language} {mode}: {rate:.2f} viseme changes/s, {phonemes:.2f} phonemes/s")
    assert rate > 0.7 * phonemes


def test_the_mouth_anticipates_its_sound() -> None:
    m = mapper(**QUIET)
    track = m.map([Phoneme(0.0, 1.0, "_"), Phoneme(1.0, 1.4, "A:"), Phoneme(1.4, 2.0, "_")], 2.0)
    times = np.arange(0.8, 1.2, 0.001)
    aa = np.array([track.value("aa", t) for t in times])
    first_10 = 1.0 - times[np.argmax(aa >= 0.1)]
    first_50 = 1.0 - times[np.argmax(aa >= 0.5)]
    print(f"aa shows 10% {first_10 * 1000:.0f} ms and 50% {first_50 * 1000:.0f} ms before its sound")
    lead = m.config.lead  # the whole mouth leads by this; anticipation starts it earlier still
    assert 0.02 <= first_10 - lead <= 0.045
    assert -0.01 <= first_50 - lead <= 0.02


@pytest.mark.parametrize("mode", ["dominance", "linear"])
def test_weights_are_a_partition_of_one(mode: str, english) -> None:
    events, end = english
    track = mapper(coarticulation=mode, **QUIET).map(events, end)
    w = viseme_matrix(track, np.arange(0.0, end, 0.01))
    assert w.min() >= -1e-6 and w.max() <= 1.0 + 1e-6
    assert np.abs(w.sum(axis=1) - 1.0).max() < 0.02


def test_linear_mode_holds_each_state_and_morphs_linearly() -> None:
    m = mapper(coarticulation="linear", **QUIET)
    track = m.map([Phoneme(0.0, 0.5, "_"), Phoneme(0.5, 1.0, "A:"), Phoneme(1.0, 1.5, "u:")], 1.5)
    lead, ramp = m.config.lead, m.config.transition / 2
    assert track.value("aa", 0.75 - lead) == pytest.approx(1.0)
    a, b = 1.0 - ramp - lead, 1.0 + ramp - lead  # the morph from aa to ou
    mid = track.value("ou", 0.5 * (a + b))
    assert mid == pytest.approx(0.5, abs=0.02)
    assert track.value("ou", a + 0.25 * (b - a)) == pytest.approx(0.25, abs=0.02)


def test_viseme_events_pass_through() -> None:
    names = ["sil", "PP", "aa", "SS", "ou", "sil"]
    events = [Viseme(0.3 * i, 0.3 * (i + 1), n) for i, n in enumerate(names)]
    m = mapper(**QUIET)
    track = m.map(events, 1.8)
    for e in events[1:-1]:
        assert track.value(e.name, 0.5 * (e.start + e.end) - m.config.lead) > 0.9


def test_glides_show_both_shapes() -> None:
    m = mapper(**QUIET)
    track = m.map([Phoneme(0.0, 0.4, "_"), Phoneme(0.4, 0.9, "aI"), Phoneme(0.9, 1.3, "_")], 1.3)
    assert max(track.value("aa", t) for t in np.arange(0.4, 0.9, 0.01)) > 0.9
    assert max(track.value("ih", t) for t in np.arange(0.4, 0.9, 0.01)) > 0.6


def test_streaming_gives_the_batch_result(english) -> None:
    events, end = english
    batch = mapper(**QUIET).map(events, end)
    live = mapper(**QUIET)
    seen = []
    for e in events:
        live.feed(e)
        live.advance(e.end)
        t = live.track.end_time
        seen.append(live.track.sample(max(0.0, t - 0.05)))  # read while it is being written
    live.finish(end)
    live.advance(end)
    assert len(seen) == len(events)
    times = np.arange(0.0, end, 0.01)
    assert np.abs(viseme_matrix(batch, times) - viseme_matrix(live.track, times)).max() < 5e-3


def test_keys_lag_the_events_by_a_bounded_time(english) -> None:
    """Live use: the mouth is known soon after the phonemes, not only at finish()."""
    events, _ = english
    m = mapper(**QUIET)
    lags = []
    for e in events:
        m.feed(e)
        if isinstance(e, Phoneme) and e.end > 2.0:
            lags.append(e.end - m.visemes.written_until)
    assert max(lags) < 1.0
    assert np.median(lags) < 0.6


def test_out_of_order_and_odd_events_do_not_crash() -> None:
    m = mapper(**QUIET)
    for e in [
        Phoneme(0.0, 0.2, "h"),
        Phoneme(0.2, 0.4, "@"),
        Phoneme(0.1, 0.3, "l"),  # goes back in time
        Phoneme(0.5, 0.5, "p"),  # zero length
        Phoneme(0.6, 0.7, "ʘ", "ipa"),  # unknown symbol
        Phoneme(0.7, 0.8, "a", "klingon"),  # unknown alphabet
        Viseme(0.8, 0.9, "nonsense"),
    ]:
        m.feed(e)
    m.finish(1.0)
    m.advance(1.0)
    assert m.track.finished
    assert m.track.value("sil", 0.99) > 0.9


def test_back_to_back_utterances_keep_their_timing(english) -> None:
    """Live sessions: utterance after utterance on one timeline, each ended by finish()."""
    events, end = english
    m = mapper(**QUIET)
    for e in events:
        m.feed(e)
    m.finish(end)
    second = [Phoneme(end, end + 0.012, "_"), Phoneme(end + 0.012, end + 0.08, "p")]
    second += [Phoneme(end + 0.08, end + 0.3, "A:"), Phoneme(end + 0.3, end + 0.6, "_")]
    for e in second:
        m.feed(e)
    m.finish(end + 0.6)
    lead = m.config.lead
    assert m.track.value("PP", end + 0.046 - lead) >= 0.95
    assert m.track.value("aa", end + 0.19 - lead) > 0.9
    assert m.track.value("sil", end + 0.59) > 0.99


def test_the_profile_can_retune_one_visemes_dominance() -> None:
    events = [Phoneme(0.0, 0.3, "_"), Phoneme(0.3, 0.45, "k"), Phoneme(0.45, 0.7, "A:")]
    events.append(Phoneme(0.7, 1.0, "_"))
    plain = mapper(**QUIET).map(events, 1.0)
    strong = mapper(dominance={"kk": {"magnitude": 3.0}}, **QUIET).map(events, 1.0)
    t = 0.46 - 0.02  # just after /k/, where /a/ takes over
    assert strong.value("kk", t) > plain.value("kk", t) + 0.1
    with pytest.raises(pydantic.ValidationError, match="not a viseme"):
        VisemeMapper.Config(dominance={"KK": {"magnitude": 2.0}})
    with pytest.raises(pydantic.ValidationError, match="magnitud"):
        VisemeMapper.Config(dominance={"kk": {"magnitud": 2.0}})
