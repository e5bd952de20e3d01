"""Piper's per-symbol sample counts turned into phonemes and words that tile the audio.

Piper feeds its model one id per IPA code point (a stress mark, a length mark and a
space are ids of their own) with a padding id after each, and the model says how
many samples each id lasts; piper.voice sums each symbol with the padding after it.
A padding id is the passage from one symbol to the next, so here its samples are
shared between the two (the starts then agree better with an independent espeak+DTW
alignment of the same audio than piper's sums do). The symbols then become the phonemes a mouth shows: a stress mark's time goes to the
phoneme it stresses, a length mark and a diacritic join the phoneme before them, a
diphthong or affricate written as two code points is one phoneme, a space's time
starts the word after it, and the sentence's start and end and its punctuation are
pauses. Word groups are what stands between spaces and punctuation.
"""

from __future__ import annotations

import unicodedata
from collections.abc import Collection, Sequence
from dataclasses import dataclass

PAUSE = "_"
STRESS = frozenset("ˈˌ")
JOINS_BEFORE = frozenset("ːˑ")
SILENT = frozenset("^$_")
"""Piper's sentence start and end and its padding: no sound of their own."""


@dataclass
class Unit:
    """A phoneme to be, in samples from the start of the piece; `group` is its word (-1: a pause)."""

    start: int
    end: int
    symbol: str
    group: int


def is_letter(symbol: str) -> bool:
    return any(unicodedata.category(c)[0] == "L" for c in symbol)


def centred_alignment(symbols: Sequence[tuple[str, int]], id_samples: Sequence[int]) -> list[tuple[str, int]]:
    """Each symbol's samples with half of the padding before and after it; `symbols` are piper's
    (symbol, how many ids: its own then one padding, the sentence's end without one)."""
    out: list[tuple[str, int]] = []
    at = carry = 0
    for symbol, count in symbols:
        ids = [int(n) for n in id_samples[at : at + count]]
        at += count
        padded = count > 1 or symbol != "$"
        pad = ids[-1] if padded and ids else 0
        passed = pad // 2
        out.append((symbol, carry + sum(ids) - passed))
        carry = passed
    if carry and out:
        out[-1] = (out[-1][0], out[-1][1] + carry)
    return out


def phoneme_units(alignment: Sequence[tuple[str, int]], start: int, digraphs: Collection[str]) -> list[Unit]:
    """Units that tile [start, start + the samples of `alignment`), and their word groups."""
    units: list[Unit] = []
    at = start
    stress_from: int | None = None
    group = 0
    in_word = False
    for symbol, count in alignment:
        begin, at = at, at + int(count)
        last = units[-1] if units else None
        if symbol in STRESS:
            stress_from = begin if stress_from is None else stress_from
            continue
        joins = symbol in JOINS_BEFORE or all(unicodedata.category(c) == "Mn" for c in symbol)
        if symbol == " " and in_word:
            stress_from = begin
            group, in_word = group + 1, False
            continue
        if symbol == " " or joins:  # the time ends what came before: a word, or a pause
            if last is None:
                units.append(Unit(begin, at, PAUSE, -1))
            else:
                last.end = at
                if joins and in_word:
                    last.symbol += symbol
            stress_from = None
            if symbol == " " and in_word:
                group, in_word = group + 1, False
            continue
        if symbol in SILENT or not is_letter(symbol):  # sentence edges and punctuation
            if in_word:
                group, in_word = group + 1, False
            if last is not None and last.group < 0 and stress_from is None:
                last.end = at
            else:
                units.append(Unit(stress_from if stress_from is not None else begin, at, PAUSE, -1))
            stress_from = None
            continue
        if in_word and last is not None and last.group == group and last.symbol + symbol in digraphs:
            last.symbol += symbol
            last.end = at
        else:
            units.append(Unit(stress_from if stress_from is not None else begin, at, symbol, group))
        stress_from = None
        in_word = True
    if stress_from is not None:  # a stress mark with nothing after it: its time ends the last unit
        if units:
            units[-1].end = at
        else:
            units.append(Unit(start, at, PAUSE, -1))
    return units


def renumber_groups(units: list[Unit], first: int) -> int:
    """Number the word groups of `units` on from `first` (a piece is several sentences); the next."""
    seen: dict[int, int] = {}
    for unit in units:
        if unit.group >= 0:
            unit.group = seen.setdefault(unit.group, first + len(seen))
    return first + len(seen)


def group_spans(units: Sequence[Unit]) -> dict[int, tuple[int, int, str]]:
    """Each word group's first sample, end sample and phonemes (joined)."""
    spans: dict[int, tuple[int, int, str]] = {}
    for unit in units:
        if unit.group < 0:
            continue
        if unit.group in spans:
            begin, _, text = spans[unit.group]
            spans[unit.group] = (begin, unit.end, text + unit.symbol)
        else:
            spans[unit.group] = (unit.start, unit.end, unit.symbol)
    return spans
