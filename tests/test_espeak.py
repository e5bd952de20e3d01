"""The espeak synthesizer against the real libespeak-ng (from the espeakng-loader wheel)."""

from __future__ import annotations

import itertools
import threading

import click
import numpy as np
import pytest
from click.testing import CliRunner
from pydantic import ValidationError

from mimika.pipeline.errors import ConfigError, StageError
from mimika.pipeline.events import AudioChunk, Emotion, Mark, Phoneme, Sentence, Word
from mimika.pipeline.pieces import WORD_PATTERN
from mimika.pipeline.plugins import load_registry
from mimika.pipeline.text import parse_marked_text
from mimika.plugins.espeak.synth import EspeakSynthesizer
from mimika.plugins.espeak.timeline import is_pause

Config = EspeakSynthesizer.Config
VOWELS = set("aeiouAEIOU@3V0")


def run(synth: EspeakSynthesizer, source: str):
    chunks, events = [], []
    for item in synth.synthesize(parse_marked_text(source)):
        (chunks if isinstance(item, AudioChunk) else events).append(item)
    return chunks, events


def audio(chunks: list[AudioChunk]) -> np.ndarray:
    return np.concatenate([c.samples for c in chunks])


def of(events, kind):
    return [e for e in events if isinstance(e, kind)]


@pytest.fixture(scope="module")
def synth() -> EspeakSynthesizer:
    return EspeakSynthesizer(Config(voice="en-us"))


def test_registry_factory_builds_the_stage() -> None:
    registration = load_registry().get("synthesizer", "espeak")
    stage = registration.factory(registration.factory.Config(voice="en", rate=160), None)
    assert stage.sample_rate == 22050 and stage.alphabet == "espeak" and stage.timing == "exact"
    chunks, events = run(stage, "Hi there.")
    assert len(audio(chunks)) > 0.2 * stage.sample_rate and of(events, Phoneme)


def test_hello_joy_world_phonemes_tile_the_audio_and_emotion_falls_between_words(synth) -> None:
    text = parse_marked_text("Hello [joy] world")
    chunks, events = run(synth, text.source)
    # chunks are contiguous on one sample line and int16-exact
    position = 0
    for chunk in chunks:
        assert chunk.start_sample == position and chunk.samples.dtype == np.float32
        position = chunk.end_sample
    pcm = audio(chunks)
    scaled = pcm * 32768.0
    assert np.array_equal(scaled, np.round(scaled)) and scaled.min() >= -32768 and scaled.max() <= 32767
    total = len(pcm) / synth.sample_rate

    phonemes = of(events, Phoneme)
    assert phonemes[0].start == 0.0 and phonemes[-1].end == pytest.approx(total, abs=1e-9)
    for a, b in itertools.pairwise(phonemes):
        assert a.end == b.start and a.start < a.end
    starts = [e.start for e in events if not isinstance(e, Sentence)]
    assert starts == sorted(starts)

    hello, world = of(events, Word)
    assert (hello.text, world.text) == ("Hello", "world")
    assert text.source[hello.char_start : hello.char_end] == "Hello"
    assert text.source[world.char_start : world.char_end] == "world"
    (joy,) = of(events, Emotion)
    assert joy.name == "joy" and joy.intensity == 1.0
    assert hello.end <= joy.start <= world.start
    hello_phonemes = [p for p in phonemes if hello.start <= p.start < hello.end]
    world_phonemes = [p for p in phonemes if world.start <= p.start < world.end]
    assert [p.symbol for p in hello_phonemes] == ["h", "@", "l", "'oU"]
    assert hello_phonemes[-1].end <= joy.start <= world_phonemes[0].start

    rate = synth.sample_rate
    for p in phonemes:
        segment = pcm[int(p.start * rate) : int(p.end * rate)]
        rms = float(np.sqrt(np.mean(segment**2)))
        if set(p.symbol) & VOWELS and not is_pause(p.symbol):
            assert rms > 0.03, p
    quiet = [p for p in phonemes if is_pause(p.symbol) and p.end - p.start > 0.1]
    assert quiet and all(
        np.abs(pcm[int(p.start * rate) + 200 : int(p.end * rate)]).max() < 0.01 for p in quiet
    )
    (sentence,) = of(events, Sentence)
    assert sentence.start == 0.0 and sentence.end == pytest.approx(total)


def test_ukrainian_voice_speaks_with_phoneme_events() -> None:
    uk = EspeakSynthesizer(Config(voice="uk", alphabet="ipa"))
    text = parse_marked_text("Добрий день, [joy 60%] як справи?")
    chunks, events = run(uk, text.source)
    phonemes = of(events, Phoneme)
    assert len(audio(chunks)) > 0.8 * uk.sample_rate
    assert len([p for p in phonemes if not is_pause(p.symbol)]) >= 12
    assert all(p.alphabet == "ipa" for p in phonemes)
    assert any("ˈ" in p.symbol for p in phonemes)
    words = of(events, Word)
    assert [w.text for w in words] == ["Добрий", "день", "як", "справи"]
    assert [text.source[w.char_start : w.char_end] for w in words] == [w.text for w in words]
    (joy,) = of(events, Emotion)
    assert joy.intensity == pytest.approx(0.6) and words[1].end <= joy.start <= words[2].start


def test_repeated_synthesis_is_identical(synth) -> None:
    first = run(synth, "Repeat [sadness] after me, please.")
    run(synth, "Something else in between, which leaves espeak's state elsewhere.")
    second = run(synth, "Repeat [sadness] after me, please.")
    assert np.array_equal(audio(first[0]), audio(second[0]))
    assert first[1] == second[1]


def test_marks_break_and_prosody(synth) -> None:
    _, events = run(synth, 'One <mark name="beat"/> two <break time="600ms"/> three.')
    (beat,) = of(events, Mark)
    words = of(events, Word)
    assert beat.name == "beat" and words[0].end <= beat.start <= words[1].start
    gap = words[2].start - words[1].end
    assert gap >= 0.55
    normal, _ = run(synth, "This sentence is spoken at an ordinary pace.")
    slow, _ = run(synth, '<prosody rate="x-slow">This sentence is spoken at an ordinary pace.</prosody>')
    assert len(audio(slow)) > 1.3 * len(audio(normal))


def test_profile_rate_pitch_volume_change_the_audio() -> None:
    text = "Counting the words per minute."
    fast = audio(run(EspeakSynthesizer(Config(rate=300)), text)[0])
    slow = audio(run(EspeakSynthesizer(Config(rate=120)), text)[0])
    assert len(slow) > 1.6 * len(fast)
    soft = audio(run(EspeakSynthesizer(Config(volume=40)), text)[0])
    loud = audio(run(EspeakSynthesizer(Config(volume=100)), text)[0])
    assert np.abs(soft).max() < 0.7 * np.abs(loud).max()
    low = audio(run(EspeakSynthesizer(Config(pitch=10)), text)[0])
    assert not np.array_equal(low[: len(loud)], loud[: len(low)])


def test_ipa_alphabet() -> None:
    ipa = EspeakSynthesizer(Config(alphabet="ipa"))
    _, events = run(ipa, "Hello world")
    symbols = [p.symbol for p in of(events, Phoneme) if not is_pause(p.symbol)]
    assert symbols[:4] == ["h", "ə", "l", "ˈoʊ"]


def test_first_chunk_comes_before_a_long_text_is_synthesized() -> None:
    synth = EspeakSynthesizer(Config(queue_chunks=1))
    stream = synth.synthesize("This is one sentence of a long text. " * 200)
    first = next(stream)
    assert isinstance(first, AudioChunk) and first.start_sample == 0
    workers = [t for t in threading.enumerate() if t.name == "espeak-synth"]
    assert workers and workers[0].is_alive()  # held back by the bounded queue, not finished
    stream.close()  # stops the synthesis and frees the engine
    assert not workers[0].is_alive()
    chunks, _ = run(synth, "Free again.")
    assert chunks


def test_nested_synthesis_in_one_thread_fails_instead_of_hanging(synth) -> None:
    outer = synth.synthesize("Outer text that keeps the engine busy for a while. " * 20)
    next(outer)
    with pytest.raises(StageError, match="one at a time"):
        next(synth.synthesize("inner"))
    outer.close()


@pytest.mark.parametrize(
    ("source", "message"),
    [
        ("", "empty"),
        ("   ", "empty"),
        ("[joy] [sadness 20%]", "only markers"),
        ("[nope] hi", "unknown emotion"),
    ],
)
def test_bad_text_is_a_one_line_error(synth, source: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message) as info:
        synth.synthesize(source)
    assert "\n" not in str(info.value)


def test_text_over_the_limit_is_refused(synth) -> None:
    with pytest.raises(ConfigError, match="max_chars"):
        synth.synthesize("word " * 210_000)  # a megabyte


def test_unknown_voice_lists_close_matches() -> None:
    with pytest.raises(ConfigError, match=r"no voice 'en-uss'.*en-us"):
        EspeakSynthesizer(Config(voice="en-uss"))


def test_rate_out_of_range_and_unknown_keys_are_refused() -> None:
    with pytest.raises(ValidationError, match="rate"):
        Config(rate=1000)
    with pytest.raises(ValidationError, match="extra"):
        Config(voise="en")


def test_missing_library_names_the_package(tmp_path) -> None:
    with pytest.raises(ConfigError, match="libespeak-ng1"):
        EspeakSynthesizer(Config(library=str(tmp_path / "libespeak-ng.so.1")))


def test_voices_command_lists_voices() -> None:
    from mimika.plugins.espeak import mimika_commands

    @click.group()
    def cli() -> None:
        pass

    mimika_commands(cli)
    result = CliRunner().invoke(cli, ["voices", "--language", "uk"])
    assert result.exit_code == 0 and "uk" in result.output and "Ukrainian" in result.output
    result = CliRunner().invoke(cli, ["voices"])
    assert "en-us" in result.output and len(result.output.splitlines()) > 50
    result = CliRunner().invoke(cli, ["voices", "-l", "xx-nope"])
    assert result.exit_code != 0 and "no voice" in result.output


def test_long_text_goes_in_sections_on_one_continuous_timeline(synth, monkeypatch) -> None:
    import mimika.plugins.espeak.synth as module

    monkeypatch.setattr(module, "SECTION_CHARS", 120)
    sentences = [f"Sentence number {i} [joy {10 * i}%] is <emphasis>here</emphasis> now." for i in range(8)]
    text = parse_marked_text(" ".join(sentences))
    parts = list(module.sections(text))
    assert len(parts) >= 3 and "".join(p.text for p in parts) == text.text
    chunks, events = run(synth, text.source)
    position = 0
    for chunk in chunks:
        assert chunk.start_sample == position
        position = chunk.end_sample
    phonemes = of(events, Phoneme)
    assert phonemes[0].start == 0 and phonemes[-1].end == pytest.approx(position / synth.sample_rate)
    assert all(a.end == b.start for a, b in itertools.pairwise(phonemes))
    emotions = of(events, Emotion)
    assert [round(e.intensity, 2) for e in emotions] == [round(0.1 * i, 2) for i in range(8)]
    words = of(events, Word)
    assert all(text.source[w.char_start : w.char_end] == w.text for w in words)
    here = [w for w in words if w.text == "here"]
    assert len(here) == 8
    for emotion, word in zip(emotions, here, strict=True):
        assert emotion.start < word.start


def test_sections_keep_spans_whole_and_every_marker_once() -> None:
    from mimika.plugins.espeak.synth import sections

    source = (
        "no sentence ends here just words [joy] " * 6
        + '<prosody rate="slow">a long slow span that must stay whole. and more of it. </prosody>'
        + "then. [anger 30%] some end."
    )
    text = parse_marked_text(source)
    parts = list(sections(text, size=50))
    assert len(parts) >= 4 and "".join(p.text for p in parts) == text.text
    assert sum(len(p.markers) for p in parts) == len(text.markers)
    (span,) = [s for p in parts for s in p.spans]
    whole = next(p for p in parts if p.spans)
    assert whole.text[span.start : span.end].startswith("a long slow span") and span.end <= len(whole.text)
    for part in parts:  # every part still points into the original source
        assert part.source == source
        assert all(source[part.source_position(i)] == c for i, c in enumerate(part.text))


def test_repeatable_reloads_the_library_and_can_be_turned_off() -> None:
    steady = EspeakSynthesizer(Config(repeatable=False))
    before = steady.engine.lib
    chunks, events = run(steady, "Still speaks.")
    assert chunks and of(events, Phoneme) and steady.engine.lib is before
    fresh = EspeakSynthesizer(Config(repeatable=True))
    run(fresh, "Speaks from a freshly loaded library.")
    assert fresh.engine.lib is not before


def test_a_marker_that_opens_a_sentence_lands_on_its_first_word():
    """espeak drops an SSML mark at a sentence start; the synthesizer places it by the word instead."""
    from mimika.pipeline.events import Emotion, Word
    from mimika.pipeline.text import parse_marked_text
    from mimika.plugins.espeak.synth import EspeakSynthesizer

    text = parse_marked_text("Hello there. [surprise 60%] What a lovely day!")
    events = [e for e in EspeakSynthesizer().synthesize(text) if isinstance(e, (Emotion, Word))]
    words = [e for e in events if isinstance(e, Word)]
    (emotion,) = [e for e in events if isinstance(e, Emotion)]
    what = next(w for w in words if w.text == "What")
    assert (emotion.name, emotion.intensity) == ("surprise", 0.6)
    assert emotion.start == what.start > words[1].end
    assert text.source[what.char_start : what.char_end] == "What"


JOINED = {
    "en-us": "I do not know. It did not work. She does not care. We could not stay. "
    "They would not have come. We have not seen it. It is here. I cannot go. Don't stop.",
    "en-gb-x-rp": "I do not know. It did not work. He would not have seen it.",
    "de": "Ich weiß es nicht. Das ist nicht gut.",
    "uk": "Я не знаю. Мій брат переніс п'ять великих коробок.",
}


@pytest.mark.parametrize("voice", sorted(JOINED))
def test_every_word_of_the_text_is_a_word_event_with_time(voice) -> None:
    """espeak speaks "did not" as one word and reports no event for "not"; the words it
    joins share the span, so captions never drop a "not"."""
    text = parse_marked_text(JOINED[voice])
    events = EspeakSynthesizer(EspeakSynthesizer.Config(voice=voice)).synthesize(text)
    words = [e for e in events if isinstance(e, Word)]
    assert [w.text for w in words] == [m.group() for m in WORD_PATTERN.finditer(text.text)]
    assert all(w.end - w.start >= 0.03 for w in words), [(w.text, w.end - w.start) for w in words]
    assert all(a.end <= b.start + 1e-9 for a, b in itertools.pairwise(words))
    assert all(text.source[w.char_start : w.char_end] == w.text for w in words)


def test_a_number_read_as_several_words_is_one_word() -> None:
    text = parse_marked_text("In 1999 we met 42 cats.")
    words = [e for e in EspeakSynthesizer().synthesize(text) if isinstance(e, Word)]
    assert [w.text for w in words] == ["In", "1999", "we", "met", "42", "cats"]


def test_every_voice_name_the_voices_command_prints_is_accepted_with_a_variant() -> None:
    """`mimika voices` prints languages ("en-gb"), which are not all espeak voice names."""
    from mimika.plugins.espeak.binding import engine
    from mimika.plugins.espeak.commands import voice_table

    names = [line.split()[0] for line in voice_table()]
    assert "en-gb" in names
    espeak = engine()
    for name in names:
        for variant in ("", "+f3"):
            espeak.set_voice(name + variant)  # raises ConfigError if refused
    words = [e for e in EspeakSynthesizer(EspeakSynthesizer.Config(voice="en-gb+f3")).synthesize(
        parse_marked_text("Good morning.")) if isinstance(e, Word)]  # fmt: skip
    assert [w.text for w in words] == ["Good", "morning"]
