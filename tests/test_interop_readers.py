"""Reading files other programs wrote: TextGrids written by praatio (long and short,
UTF-8 and UTF-16), and samples that follow the published formats in tests/data/interop."""

from __future__ import annotations

import codecs
import logging
import shutil
from pathlib import Path

import numpy as np
import pytest
from praatio import textgrid as praat

from mimika.pipeline import visemes as sets
from mimika.pipeline.audio import write_wav
from mimika.pipeline.errors import ConfigError
from mimika.pipeline.events import Emotion, Mark, Phoneme, Sentence, Viseme, Word
from mimika.pipeline.plugins import load_registry
from mimika.pipeline.transcript import pick_format
from mimika.plugins.interop import builtin_formats
from mimika.plugins.interop.textgrid import TextGrid

DATA = Path(__file__).parent / "data" / "interop"


def read(path: Path, name: str | None = None):
    return pick_format(path, builtin_formats(), name).read(path)


def of(transcript, cls):
    return [e for e in transcript.events if isinstance(e, cls)]


def test_plugin_registers_every_format_through_the_hook():
    registry = load_registry()
    names = registry.names("transcript_format")
    for name in (
        "rhubarb-json",
        "rhubarb-tsv",
        "rhubarb-xml",
        "polly",
        "azure-visemes",
        "textgrid",
        "mbrola",
    ):
        assert name in names
        assert registry.items["transcript_format"][name].plugin == "interop"
    assert "mimika" in names  # the project's own format still wins .jsonl


@pytest.mark.parametrize(
    ("filename", "expected"),
    [
        ("x.json", "rhubarb-json"),
        ("x.tsv", "rhubarb-tsv"),
        ("x.xml", "rhubarb-xml"),
        ("x.marks", "polly"),
        ("x.polly.json", "polly"),
        ("x.azure.json", "azure-visemes"),
        ("x.TextGrid", "textgrid"),
        ("x.pho", "mbrola"),
    ],
)
def test_format_is_chosen_by_extension_in_the_registry(filename, expected):
    formats = {n: r.factory for n, r in load_registry().items["transcript_format"].items()}
    assert pick_format(Path(filename), formats).name == expected


# --- Praat TextGrids written by praatio -------------------------------------------------


def mfa_like_grid(path: Path, fmt: str) -> None:
    """What Montreal Forced Aligner writes: a words and a phones tier, ARPAbet with stress."""
    grid = praat.Textgrid()
    words = [(0.12, 0.46, "hello"), (0.46, 0.93, "world")]
    phones = [
        (0.12, 0.19, "HH"), (0.19, 0.26, "AH0"), (0.26, 0.33, "L"), (0.33, 0.46, "OW1"),
        (0.46, 0.56, "W"), (0.56, 0.71, "ER1"), (0.71, 0.82, "L"), (0.82, 0.93, "D"),
    ]  # fmt: skip
    grid.addTier(praat.IntervalTier("speaker1 - words", words, 0, 1.05))
    grid.addTier(praat.IntervalTier("speaker1 - phones", phones, 0, 1.05))
    grid.addTier(praat.PointTier("events", [(0.2, "emotion:joy:60"), (0.7, "look-left")], 0, 1.05))
    grid.save(str(path), format=fmt, includeBlankSpaces=True)


@pytest.mark.parametrize("fmt", ["long_textgrid", "short_textgrid"])
def test_praatio_textgrid_long_and_short(tmp_path, fmt):
    path = tmp_path / "speech.TextGrid"
    mfa_like_grid(path, fmt)
    transcript = read(path)
    assert transcript.alphabet == "arpabet"
    assert transcript.duration == pytest.approx(1.05)
    phones = of(transcript, Phoneme)
    assert [p.symbol for p in phones] == ["HH", "AH0", "L", "OW1", "W", "ER1", "L", "D"]
    assert phones[0].start == pytest.approx(0.12) and phones[-1].end == pytest.approx(0.93)
    assert all(p.alphabet == "arpabet" for p in phones)
    words = of(transcript, Word)
    assert [w.text for w in words] == ["hello", "world"]
    assert transcript.text == "hello world"
    assert [transcript.text[w.char_start : w.char_end] for w in words] == ["hello", "world"]
    assert of(transcript, Emotion) == [Emotion(0.2, "joy", 0.6)]
    assert of(transcript, Mark) == [Mark(0.7, "look-left")]
    starts = [e.start for e in transcript.events]
    assert starts == sorted(starts)
    # every phoneme maps to a canonical viseme without a guess
    assert all(sets.is_known(p.symbol, p.alphabet) for p in phones)


@pytest.mark.parametrize("bom", [codecs.BOM_UTF16_BE, codecs.BOM_UTF16_LE])
def test_praatio_textgrid_reencoded_as_utf16_with_ipa(tmp_path, bom):
    grid = praat.Textgrid()
    grid.addTier(
        praat.IntervalTier("segments", [(0.0, 0.1, "ʃ"), (0.1, 0.25, "iː"), (0.3, 0.4, "ð")], 0, 0.5)
    )
    grid.addTier(praat.IntervalTier("word", [(0.0, 0.25, "she"), (0.3, 0.4, "the")], 0, 0.5))
    utf8 = tmp_path / "utf8.TextGrid"
    grid.save(str(utf8), format="short_textgrid", includeBlankSpaces=True)
    path = tmp_path / "utf16.TextGrid"
    codec = "utf-16-be" if bom == codecs.BOM_UTF16_BE else "utf-16-le"
    path.write_bytes(bom + utf8.read_text(encoding="utf-8").encode(codec))
    transcript = read(path)
    assert transcript.alphabet == "ipa"
    assert [p.symbol for p in of(transcript, Phoneme)] == ["ʃ", "iː", "ð"]
    assert [w.text for w in of(transcript, Word)] == ["she", "the"]


def test_praat_latin1_textgrid(tmp_path):
    """Praat's default output encoding writes Latin-1 when the text fits in it."""
    grid = praat.Textgrid()
    grid.addTier(praat.IntervalTier("words", [(0.0, 0.4, "café")], 0, 0.5))
    grid.addTier(
        praat.IntervalTier("phones", [(0.0, 0.1, "k"), (0.1, 0.2, "a"), (0.2, 0.3, "f"), (0.3, 0.4, "e")])
    )
    utf8 = tmp_path / "utf8.TextGrid"
    grid.save(str(utf8), format="long_textgrid", includeBlankSpaces=True)
    path = tmp_path / "latin1.TextGrid"
    path.write_bytes(utf8.read_text(encoding="utf-8").encode("latin-1"))
    transcript = read(path)
    assert [w.text for w in of(transcript, Word)] == ["café"]
    assert transcript.alphabet == "x-sampa"


def test_textgrid_tiers_guessed_when_not_named(tmp_path):
    grid = praat.Textgrid()
    grid.addTier(praat.IntervalTier("Tier 1", [(0.0, 0.5, "hello"), (0.5, 0.9, "there")], 0, 1.0))
    phones = [
        (0.0, 0.1, "h"),
        (0.1, 0.2, "E"),
        (0.2, 0.3, "l"),
        (0.3, 0.5, "@U"),
        (0.5, 0.6, "D"),
        (0.6, 0.9, "E@"),
    ]
    grid.addTier(praat.IntervalTier("Tier 2", phones, 0, 1.0))
    path = tmp_path / "guess.TextGrid"
    grid.save(str(path), format="long_textgrid", includeBlankSpaces=True)
    transcript = read(path)
    assert [p.symbol for p in of(transcript, Phoneme)] == ["h", "E", "l", "@U", "D", "E@"]
    assert transcript.alphabet == "x-sampa"
    assert [w.text for w in of(transcript, Word)] == ["hello", "there"]


def test_textgrid_alphabet_can_be_given_and_must_be_known(tmp_path):
    path = tmp_path / "a.TextGrid"
    mfa_like_grid(path, "long_textgrid")
    assert TextGrid(alphabet="ipa").read(path).alphabet == "ipa"
    with pytest.raises(ConfigError, match=r"unknown phoneme alphabet 'klingon' \(known: espeak, ipa"):
        TextGrid(alphabet="klingon")


def test_textgrid_sample_in_mfa_layout():
    transcript = read(DATA / "hello_mfa.TextGrid")
    assert [p.symbol for p in of(transcript, Phoneme)] == ["HH", "AH0", "L", "OW1", "W", "ER1", "L", "D"]
    assert transcript.text == "hello world"


# --- Rhubarb Lip Sync -------------------------------------------------------------------

RHUBARB_SHAPES = ["X", "C", "H", "E", "F", "E", "H", "B", "X"]
RHUBARB_STARTS = [0.0, 0.09, 0.17, 0.31, 0.45, 0.53, 0.67, 0.81, 0.95]


@pytest.mark.parametrize("name", ["hello.json", "hello.tsv", "hello.xml"])
def test_rhubarb_results_become_visemes(name):
    transcript = read(DATA / name)
    visemes = of(transcript, Viseme)
    expected = [sets.from_rhubarb(s) for s in RHUBARB_SHAPES]
    assert [v.name for v in visemes[: len(expected)]] == expected
    assert [v.start for v in visemes[: len(expected)]] == RHUBARB_STARTS
    assert visemes[1].end == 0.17
    assert transcript.end_time() == pytest.approx(1.27)
    assert transcript.alphabet == "viseme"
    if name.endswith(".tsv"):  # Rhubarb's closing X lasts no time and marks the end
        assert visemes[-1] == Viseme(1.27, 1.27, "sil")
    else:
        assert visemes[-1] == Viseme(0.95, 1.27, "sil")


@pytest.mark.parametrize("name", ["hello.json", "hello.xml"])
def test_rhubarb_sound_file_found_beside_the_result(tmp_path, name):
    shutil.copy(DATA / name, tmp_path / name)
    assert read(tmp_path / name).audio_path is None  # C:\Users\anna\lipsync\hello.wav is not here
    write_wav(tmp_path / "hello.wav", np.zeros(1000, np.float32), 16000)
    found = read(tmp_path / name)
    assert found.audio_path == tmp_path / "hello.wav"
    assert found.sample_rate == 16000


# --- Amazon Polly ------------------------------------------------------------------------


def test_polly_speech_marks_from_the_aws_example():
    transcript = read(DATA / "mary.marks")
    assert transcript.text == "Mary had a little lamb."
    words = of(transcript, Word)
    assert [w.text for w in words] == ["Mary", "had", "a", "little", "lamb"]
    assert [transcript.text[w.char_start : w.char_end] for w in words] == [w.text for w in words]
    assert words[0].start == 0.006 and words[0].end == 0.373
    assert words[-1].end == 1.3  # cut at the closing "sil"
    visemes = of(transcript, Viseme)
    assert visemes[0] == Viseme(0.006, 0.073, sets.from_polly("p"))
    assert visemes[-1] == Viseme(1.3, 1.3, "sil")
    assert of(transcript, Sentence) == [Sentence(0.0, 1.3)]


def test_polly_ssml_marks_become_marks_and_emotions():
    transcript = read(DATA / "mary_ssml.marks")
    assert of(transcript, Emotion) == [Emotion(1.208, "joy", 0.6)]
    assert of(transcript, Mark) == [Mark(1.6, "end")]
    words = of(transcript, Word)
    assert words[1].text == "had" and words[1].end == 0.604  # the pause's "sil" ends it
    assert [transcript.text[w.char_start : w.char_end] for w in words] == [w.text for w in words]


def test_polly_marks_in_a_plain_json_file_are_recognised(tmp_path):
    shutil.copy(DATA / "mary.marks", tmp_path / "mary.json")
    assert of(read(tmp_path / "mary.json"), Word) == of(read(DATA / "mary.marks"), Word)


# --- Azure -------------------------------------------------------------------------------


def test_azure_viseme_events():
    transcript = read(DATA / "hello.azure.json")
    visemes = of(transcript, Viseme)
    assert visemes[0] == Viseme(0.05, 0.1125, "sil")
    assert visemes[1] == Viseme(0.1125, 0.1875, sets.from_azure(12))
    assert visemes[-1] == Viseme(0.9375, 0.9375, "sil")
    assert len(visemes) == 11


def test_azure_sdk_spelling_and_json_lines(tmp_path):
    path = tmp_path / "log.azure.json"
    path.write_text('{"AudioOffset": 0, "VisemeId": 21}\n{"AudioOffset": 1000000, "VisemeId": 0}\n')
    assert of(read(path), Viseme) == [Viseme(0.0, 0.1, "PP"), Viseme(0.1, 0.1, "sil")]
    plain = tmp_path / "list.json"  # a plain .json holding a list is Azure's
    plain.write_text('[{"audioOffset": 0, "visemeId": 21}]')
    assert of(read(plain), Viseme) == [Viseme(0.0, 0.0, "PP")]


# --- MBROLA ------------------------------------------------------------------------------


def test_mbrola_pho_from_the_readme():
    transcript = read(DATA / "bonjour.pho")
    phones = of(transcript, Phoneme)
    assert [p.symbol for p in phones] == ["b", "o~", "Z", "u", "R"]
    assert phones[0] == Phoneme(0.051, 0.113, "b", "x-sampa")
    assert phones[-1].end == pytest.approx(0.711)
    assert transcript.duration == pytest.approx(0.720)
    assert transcript.alphabet == "x-sampa"
    assert all(sets.is_known(p.symbol, p.alphabet) for p in phones)


def test_overlaps_are_shortened_with_one_warning(tmp_path, caplog):
    path = tmp_path / "overlap.json"
    path.write_text(
        '{"mouthCues": [\n{"start": 0.0, "end": 0.2, "value": "A"},\n'
        '{"start": 0.1, "end": 0.3, "value": "B"},\n{"start": 0.25, "end": 0.4, "value": "C"}]}'
    )
    with caplog.at_level(logging.WARNING, logger="mimika.plugins.interop"):
        visemes = of(read(path), Viseme)
    assert [(v.start, v.end) for v in visemes] == [(0.0, 0.1), (0.1, 0.25), (0.25, 0.4)]
    messages = [r.getMessage() for r in caplog.records if r.name == "mimika.plugins.interop"]
    assert len(messages) == 1
    assert f"{path}:2:" in messages[0] and "2 in this file" in messages[0]


def test_emotion_mark_convention(tmp_path):
    path = tmp_path / "e.marks"
    lines = [
        '{"time":0,"type":"ssml","value":"emotion:sadness"}',
        '{"time":10,"type":"ssml","value":"emotion:joy:35%"}',
        '{"time":20,"type":"ssml","value":"smile"}',
        '{"time":30,"type":"ssml","value":"emotion:0"}',
        '{"time":40,"type":"ssml","value":"chapter-2"}',
    ]
    path.write_text("\n".join(lines))
    assert read(path).events == (
        Emotion(0.0, "sadness", 1.0),
        Emotion(0.01, "joy", 0.35),
        Emotion(0.02, "joy", 1.0),
        Mark(0.03, "emotion:0"),  # Mimika's own numbered marker: only the text says which
        Mark(0.04, "chapter-2"),
    )


def test_textgrid_phone_tier_may_name_its_alphabet(tmp_path):
    from mimika.pipeline.transcript import Transcript

    spoken = Transcript(
        events=(Phoneme(0.0, 0.1, "h", "espeak"), Phoneme(0.1, 0.3, "@U", "espeak")), alphabet="espeak"
    )
    path = tmp_path / "espeak.TextGrid"
    TextGrid().write(spoken, path)
    assert 'name = "phones (espeak)"' in path.read_text()
    back = read(path)
    assert back.alphabet == "espeak" and back.events == spoken.events
    grid = praat.Textgrid()  # a bracket that names no alphabet is a label, not an alphabet
    grid.addTier(praat.IntervalTier("phones (speaker 1)", [(0.0, 0.1, "ʃ"), (0.1, 0.2, "i")], 0, 0.3))
    grid.save(str(tmp_path / "s.TextGrid"), format="short_textgrid", includeBlankSpaces=True)
    assert read(tmp_path / "s.TextGrid").alphabet == "ipa"


def test_the_plugin_registers_the_formats_builtin_formats_lists_in_its_order():
    from mimika.plugins.interop import FORMATS, builtin_formats

    made = builtin_formats()
    assert list(FORMATS) == list(made)
    registry = load_registry()
    for name, fmt in made.items():
        assert type(registry.get("transcript_format", name).factory) is type(fmt)
