"""Viseme sets and phoneme tables: complete for what espeak-ng says, conversions consistent."""

from __future__ import annotations

import logging
import struct
from pathlib import Path

import espeakng_loader
import pytest

from mimika.pipeline import visemes as sets
from mimika.pipeline.channels import VISEMES
from mimika.pipeline.events import Phoneme
from mimika.pipeline.plugins import load_registry

ENGLISH = [
    "The quick brown fox jumps over the lazy dog.",
    "She sells sea shells by the sea shore, thinking thoughts of thistles and zebras.",
    "Which church judges measure the pleasure of beige vision?",
    "How now brown cow, the boy's toy is in the oil by the poor tourist's bureau.",
    "Yes, we'll ring the singing bell; hurry, worry, bird, word, nurse, cure, fire, hour, our, air, ear.",
    "Azure treasure: ought, caught, cot, cat, cut, put, putt, pit, pet, pot, boot, bait, bite, about.",
    "Little bottle, button, water, better, thank this Ethel, vivid, fifty, happy hamburgers.",
    "Unicode music, a queue, a huge hue, genre, loch, Bach, uh-oh, Zhivago, twelfth, sixths, rhythm.",
    "Hello! Nice to see you. It's really wonderful, isn't it? I'd love a cup of tea and some biscuits.",
]
UKRAINIAN = [
    "Чуєш їх, доцю, га? Кумедна ж ти, прощайся без ґольфів!",
    "Жебракують філософи при ґанку церкви в Гадячі, ще й шатро їхнє п'яне знаємо.",
    "Фабрикуймо гідність, лящім їжею, ґав хапаймо, з'єднавці чаш!",
    "Привіт, світе, радий тебе бачити. Як справи? Дякую, добре.",
    "Щастя, щука, джерело, дзвін, ґудзик, хліб, цвіт, сіль, кінь, день, пісня, вулиця, гай.",
    "Одинадцять, п'ятниця, сім'я, м'ясо, льон, тьохкати, їжак, ящірка, юнак, єнот, вечір, ніч.",
    "Бджола, ґедзь, дзиґа, віддзеркалення, тьмяний, зозуля, вовк, вівця, любов, осінь, Львів.",
]


def spoken_symbols(voice: str, alphabet: str, sentences: list[str]) -> set[str]:
    registry = load_registry()
    cls = registry.get("synthesizer", "espeak").factory
    synth = cls(cls.Config(voice=voice, alphabet=alphabet))
    symbols: set[str] = set()
    try:
        for sentence in sentences:
            for item in synth.synthesize(sentence):
                if isinstance(item, Phoneme):
                    assert item.alphabet == alphabet
                    symbols.add(item.symbol)
    finally:
        synth.close()
    return symbols


@pytest.mark.parametrize("alphabet", ["espeak", "ipa"])
@pytest.mark.parametrize(
    ("voice", "sentences"),
    [("en-us", ENGLISH), ("en", ENGLISH), ("uk", UKRAINIAN)],
    ids=["en-us", "en-gb", "uk"],
)
def test_every_symbol_espeak_emits_is_mapped(voice: str, sentences: list[str], alphabet: str) -> None:
    symbols = spoken_symbols(voice, alphabet, sentences)
    assert len(symbols) > 25, symbols  # a phonetically rich set really was spoken
    unmapped = sorted(s for s in symbols if not sets.is_known(s, alphabet))
    assert unmapped == [], f"{voice}/{alphabet} symbols with no table entry: {unmapped}"
    for symbol in symbols:
        assert all(v in VISEMES for v in sets.phoneme_to_visemes(symbol, alphabet))


def phontab_mnemonics(table: str) -> set[str]:
    """Every phoneme mnemonic of an espeak-ng phoneme table, with the tables it inherits."""
    data = (Path(espeakng_loader.get_data_path()) / "phontab").read_bytes()
    tables, names, pos = {}, [], 4
    for _ in range(data[0]):
        count, includes = data[pos], data[pos + 1]
        name = data[pos + 4 : pos + 36].split(b"\0")[0].decode()
        pos += 36
        entries = []
        for _ in range(count):
            mnemonic, _flags, _prog, _code, kind = struct.unpack_from("<IIHBB", data, pos)
            entries.append((struct.pack("<I", mnemonic).split(b"\0")[0].decode("latin1"), kind))
            pos += 16
        tables[name] = (includes, entries)
        names.append(name)
    found: set[str] = set()
    while True:
        includes, entries = tables[table]
        found |= {m for m, kind in entries if kind not in (1, 9)}  # not stress marks, not virtual
        if includes == 0:
            return found
        table = names[includes - 1]


@pytest.mark.parametrize("table", ["en", "en-us", "uk"])
def test_espeak_table_covers_the_whole_phoneme_inventory(table: str) -> None:
    mnemonics = phontab_mnemonics(table)
    assert len(mnemonics) > 100
    table_keys = set(sets.phoneme_table("espeak"))
    assert sorted(mnemonics - table_keys) == []


def test_stress_and_diacritics_are_stripped() -> None:
    assert sets.phoneme_to_visemes("'aI3", "espeak") == ("aa", "ih", "RR")
    assert sets.phoneme_to_visemes("ˈaɪɚ", "ipa") == ("aa", "ih", "RR")
    assert sets.phoneme_to_viseme("n̩", "ipa") == "nn"
    assert sets.phoneme_to_viseme("t̪", "ipa") == "DD"
    assert sets.phoneme_to_viseme("AY1", "arpabet") == "aa"
    assert sets.phoneme_to_viseme("hh", "arpabet") == "kk"
    assert sets.phoneme_to_viseme('"a:', "xsampa") == "aa"
    assert sets.phoneme_to_viseme("t_d", "xsampa") == "DD"
    assert sets.phoneme_to_viseme("tS", "x-sampa") == "CH"
    assert sets.phoneme_to_visemes(";", "espeak") == ()  # palatalisation keeps the mouth
    assert sets.phoneme_to_viseme("PP", "viseme") == "PP"


@pytest.mark.parametrize("alphabet", sets.ALPHABETS)
def test_every_table_maps_bilabials_and_silence(alphabet: str) -> None:
    p = {"espeak": "p", "ipa": "p", "arpabet": "P", "xsampa": "p"}[alphabet]
    m = {"espeak": "m", "ipa": "m", "arpabet": "M", "xsampa": "m"}[alphabet]
    f = {"espeak": "f", "ipa": "f", "arpabet": "F", "xsampa": "f"}[alphabet]
    assert sets.phoneme_to_viseme(p, alphabet) == "PP"
    assert sets.phoneme_to_viseme(m, alphabet) == "PP"
    assert sets.phoneme_to_viseme(f, alphabet) == "FF"


def test_unknown_symbol_warns_once_and_takes_its_letter_class(caplog: pytest.LogCaptureFixture) -> None:
    sets.phoneme_to_visemes.cache_clear()
    with caplog.at_level(logging.WARNING, logger="mimika.pipeline.visemes"):
        first = sets.phoneme_to_viseme("ʬ", "ipa")  # bilabial percussive: not in the table
        second = sets.phoneme_to_viseme("ʬ", "ipa")
        sets.phoneme_to_visemes.cache_clear()
        third = sets.phoneme_to_viseme("ʬ", "ipa")
        weird = sets.phoneme_to_viseme("§§", "espeak")
    assert first == second == third == "PP"
    assert weird in VISEMES
    warnings = [r for r in caplog.records if "ʬ" in r.getMessage()]
    assert len(warnings) == 1
    assert not sets.is_known("ʬ", "ipa")
    assert sets.phoneme_to_viseme("ʘ", "ipa") == "PP"  # bilabial click, by its name's feature


def test_unknown_alphabet_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="unknown phoneme alphabet 'klingon'"):
        sets.phoneme_to_viseme("a", "klingon")


def test_azure_round_trip_and_range() -> None:
    for name in VISEMES:
        viseme_id = sets.to_azure(name)
        assert 0 <= viseme_id <= 21
        assert sets.from_azure(viseme_id) in VISEMES
    assert {sets.from_azure(i) for i in sets.AZURE_IDS} <= set(VISEMES)
    assert sets.from_azure(21) == "PP" and sets.to_azure("PP") == 21
    assert sets.from_azure(0) == "sil" and sets.to_azure("sil") == 0
    # the canonical set survives a trip through Azure wherever Azure has its own shape
    for name in ("sil", "PP", "FF", "TH", "DD", "kk", "CH", "SS", "RR", "aa", "E", "ih", "oh", "ou"):
        assert sets.from_azure(sets.to_azure(name)) == name
    with pytest.raises(ValueError, match="0-21"):
        sets.from_azure(22)


def test_rhubarb_and_preston_blair() -> None:
    for letter in sets.RHUBARB_SHAPES:
        assert sets.to_rhubarb(sets.from_rhubarb(letter)) == letter
    assert {sets.to_rhubarb(v) for v in VISEMES} == set(sets.RHUBARB_SHAPES)
    assert sets.from_rhubarb("a") == "PP"
    assert sets.to_preston_blair("PP") == "MBP" and sets.to_preston_blair("FF") == "FV"
    for shape in sets.PRESTON_BLAIR_SHAPES:
        assert sets.from_preston_blair(shape) in VISEMES
    with pytest.raises(ValueError, match="A-H or X"):
        sets.from_rhubarb("Q")
    with pytest.raises(ValueError, match="not a canonical viseme"):
        sets.to_rhubarb("XX")


def test_polly_symbols() -> None:
    assert set(sets.POLLY) == set(
        ["p", "t", "S", "T", "f", "k", "i", "r", "s", "u", "@", "a", "e", "E", "o", "O", "sil"]
    )
    assert sets.POLLY["p"] == "PP" and sets.POLLY["f"] == "FF" and sets.POLLY["sil"] == "sil"
    assert set(sets.POLLY.values()) <= set(VISEMES)
    assert sets.from_polly("u") == "ou"


def test_viseme_names_from_other_sets() -> None:
    assert sets.viseme_from_name("PP") == "PP" and sets.viseme_from_name("pp") == "PP"
    assert sets.viseme_from_name("E") == "E"  # canonical first, then the other sets
    assert sets.viseme_from_name("A") == "PP"  # Rhubarb
    assert sets.viseme_from_name("18") == "FF"  # Azure id
    assert sets.viseme_from_name("MBP") == "PP"  # Preston Blair
    assert sets.viseme_from_name("@") == "E"  # Polly
    assert sets.viseme_from_name("gibberish") == "sil"
