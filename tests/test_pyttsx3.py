"""The pyttsx3 synthesizer, running for real (on Linux: pyttsx3's espeak driver, libespeak-ng1)."""

from __future__ import annotations

import ctypes.util
import itertools
import sys

import numpy as np
import pytest
from ci import missing

from mimika.pipeline.errors import ConfigError
from mimika.pipeline.events import AudioChunk, Emotion, Mark, Phoneme, Word
from mimika.pipeline.plugins import load_registry
from mimika.pipeline.text import parse_marked_text
from mimika.plugins.espeak.synth import EspeakSynthesizer
from mimika.plugins.pyttsx3_tts.accuracy import boundary_errors
from mimika.plugins.pyttsx3_tts.align import is_pause, is_vowel
from mimika.plugins.pyttsx3_tts.synth import Pyttsx3Synthesizer

if sys.platform.startswith("linux") and not ctypes.util.find_library("espeak-ng"):
    missing("pyttsx3's espeak driver needs the system package libespeak-ng1", module=True)

Config = Pyttsx3Synthesizer.Config


def run(synth, source: str):
    chunks, events = [], []
    for item in synth.synthesize(parse_marked_text(source)):
        (chunks if isinstance(item, AudioChunk) else events).append(item)
    return chunks, events


def of(events, kind):
    return [e for e in events if isinstance(e, kind)]


@pytest.fixture(scope="module")
def synth() -> Pyttsx3Synthesizer:
    registration = load_registry().get("synthesizer", "pyttsx3")
    return registration.factory(registration.factory.Config(voice="en-us", rate=175), None)


def test_hello_joy_world_gives_tiling_phonemes_and_emotion_between_words(synth) -> None:
    assert synth.timing == "estimated" and synth.sample_rate > 8000
    text = parse_marked_text("Hello [joy] world")
    chunks, events = run(synth, text.source)
    position = 0
    for chunk in chunks:
        assert chunk.start_sample == position
        position = chunk.end_sample
    pcm = np.concatenate([c.samples for c in chunks])
    scaled = pcm * 32768.0
    assert np.array_equal(scaled, np.round(scaled)) and np.abs(pcm).max() > 0.1
    phonemes = of(events, Phoneme)
    assert phonemes[0].start == 0.0 and phonemes[-1].end == pytest.approx(len(pcm) / synth.sample_rate)
    for a, b in itertools.pairwise(phonemes):
        assert a.end == b.start and a.start < a.end
    assert [p.symbol for p in phonemes if not is_pause(p.symbol)] == [
        "h",
        "@",
        "l",
        "'oU",
        "w",
        "'3:",
        "l",
        "d",
    ]
    hello, world = of(events, Word)
    assert text.source[hello.char_start : hello.char_end] == "Hello"
    assert text.source[world.char_start : world.char_end] == "world"
    (joy,) = of(events, Emotion)
    assert hello.end <= joy.start <= world.start
    rate = synth.sample_rate
    for p in phonemes:
        if is_vowel(p.symbol):
            segment = pcm[int(p.start * rate) : int(p.end * rate)]
            assert np.sqrt(np.mean(segment**2)) > 0.03, p


def test_estimate_is_close_to_espeaks_exact_events(synth) -> None:
    exact = EspeakSynthesizer(EspeakSynthesizer.Config(voice="en-us", rate=175))
    errors = []
    for sentence in ("The quick brown fox jumps over the lazy dog.", "Hello there, how are you doing today?"):
        estimated = of(run(synth, sentence)[1], Phoneme)
        reference = of(run(exact, sentence)[1], Phoneme)
        errors.extend(boundary_errors(estimated, reference))
    assert len(errors) >= 40
    assert np.median(errors) < 0.06  # spread with no regard to the pauses: ~0.07 s (tools/bench_synth.py)


def test_breaks_become_silence_and_marks_land_on_words(synth) -> None:
    chunks, events = run(synth, 'One. <break time="700ms"/> Two, <mark name="here"/> three.')
    words = of(events, Word)
    assert [w.text for w in words] == ["One", "Two", "three"]
    pauses = [
        p for p in of(events, Phoneme) if is_pause(p.symbol) and words[0].end <= p.start < words[1].start
    ]
    assert sum(p.end - p.start for p in pauses) >= 0.7
    pcm = np.concatenate([c.samples for c in chunks])
    rate = synth.sample_rate
    gap = pcm[int(words[0].end * rate) : int(words[1].start * rate)]
    assert len(gap) >= 0.7 * rate and np.abs(gap).max() < 0.02
    (mark,) = of(events, Mark)
    assert mark.name == "here" and mark.start == words[2].start


def test_ukrainian_text_gets_ukrainian_phonemes() -> None:
    uk = Pyttsx3Synthesizer(Config(voice="uk", alphabet="ipa"))
    _, events = run(uk, "Добрий день, як справи?")
    assert [w.text for w in of(events, Word)] == ["Добрий", "день", "як", "справи"]
    symbols = [p.symbol for p in of(events, Phoneme) if not is_pause(p.symbol)]
    assert len(symbols) >= 14 and any("ˈ" in s for s in symbols)


def test_bad_input_is_a_one_line_error(synth) -> None:
    with pytest.raises(ConfigError, match="empty"):
        synth.synthesize("")
    with pytest.raises(ConfigError, match="only markers"):
        synth.synthesize("[joy]")
    with pytest.raises(ConfigError, match="no voice 'en-uss'") as info:
        Pyttsx3Synthesizer(Config(voice="en-uss"))
    assert "\n" not in str(info.value)
