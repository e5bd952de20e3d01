"""Phoneme alphabets and viseme sets, through pipeline/visemes (the one place
their tables live), with sets' ValueErrors turned into the user's ConfigErrors."""

from __future__ import annotations

from functools import cache

from mimika.pipeline.api import ConfigError
from mimika.pipeline.api import visemes as sets


def check_alphabet(name: str, where: str) -> str:
    """`name` as given, once sets.py knows it; else an error naming the known ones."""
    try:
        sets.normalize_alphabet(name)
    except ValueError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    return name


def event_viseme(symbol: str, alphabet: str, where: str) -> str:
    """The canonical viseme a phoneme shows (an unknown symbol is guessed by sets.py, with a warning)."""
    try:
        return sets.phoneme_to_viseme(symbol, alphabet)
    except ValueError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def converted(convert, value, where: str) -> str:
    """`convert(value)` from sets.py, its ValueError (naming the known values) as a ConfigError."""
    try:
        return convert(value)
    except ValueError as exc:
        raise ConfigError(f"{where}: {exc}") from None


@cache
def to_polly(name: str) -> str:
    """Canonical viseme -> Polly symbol: the first POLLY entry showing it; nn, which Polly
    folds into its alveolar "t" (t, d, n), goes there too."""
    for symbol, canonical in sets.POLLY.items():
        if canonical == name:
            return symbol
    if name == "nn":
        return "t"
    raise ConfigError(f"viseme {name!r} has no Amazon Polly symbol")
