"""Viseme sets and phoneme tables: the canonical 15 visemes and conversions to others.

The framework's shared vocabulary: the viseme mapper, the readers and exporters of other
tools' files (Rhubarb, Azure, Polly) and any third-party plugin speak it. The tables are
data (YAML next to this module), so a new alphabet or a corrected entry is an edit, not code. An unknown phoneme never crashes: it logs one
warning per symbol and takes the class of the letter it is built on.
"""

from __future__ import annotations

import logging
import unicodedata
from functools import cache, lru_cache
from pathlib import Path
from typing import Any

import yaml

from ..channels import VISEMES

log = logging.getLogger(__name__)

HERE = Path(__file__).parent
ALPHABETS: tuple[str, ...] = ("espeak", "ipa", "arpabet", "xsampa")
"""Phoneme alphabets with a table; "viseme" (already canonical) is also accepted."""
ALIASES: dict[str, str] = {"x-sampa": "xsampa", "sampa": "xsampa", "arpa": "arpabet", "cmu": "arpabet"}
CANONICAL: frozenset[str] = frozenset(VISEMES)

_STRIP: dict[str, str] = {
    "espeak": "'\",=%",
    "ipa": "ˈˌːˑ'",
    "arpabet": "012",
    "xsampa": "\"%:=~'",
}
"""Stress and length marks each alphabet puts on a phoneme that do not change the mouth."""

_warned: set[tuple[str, str]] = set()


def _load(name: str) -> Any:
    with open(HERE / name, encoding="utf-8") as handle:
        return yaml.safe_load(handle)


def _check(values: list[str], where: str) -> tuple[str, ...]:
    bad = [v for v in values if v not in CANONICAL]
    if bad:
        raise ValueError(f"{where}: {bad} are not canonical visemes {VISEMES}")
    return tuple(values)


@cache
def phoneme_table(alphabet: str) -> dict[str, tuple[str, ...]]:
    """symbol -> the visemes it shows (several for a glide, none for a modifier)."""
    alphabet = normalize_alphabet(alphabet)
    raw = _load(f"phonemes_{alphabet}.yaml")
    table = {str(k): _check(list(v), f"phonemes_{alphabet}.yaml key {k!r}") for k, v in raw.items()}
    if alphabet == "arpabet":
        table = {k.upper(): v for k, v in table.items()}
    return table


@cache
def _sets() -> dict[str, Any]:
    data = _load("sets.yaml")
    for name in ("azure", "rhubarb", "preston_blair"):
        missing = CANONICAL - set(data[name]["to"])
        if missing:
            raise ValueError(f"sets.yaml {name}.to lacks {sorted(missing)}")
        _check(list(data[name]["from"].values()), f"sets.yaml {name}.from")
    _check(list(data["polly"].values()), "sets.yaml polly")
    _check(list(data["letters"].values()), "sets.yaml letters")
    return data


def normalize_alphabet(alphabet: str) -> str:
    key = alphabet.strip().lower()
    key = ALIASES.get(key, key)
    if key not in ALPHABETS and key != "viseme":
        raise ValueError(f"unknown phoneme alphabet '{alphabet}' (known: {', '.join(ALPHABETS)}, viseme)")
    return key


def _normalize(symbol: str, alphabet: str) -> str:
    text = symbol.strip()
    if alphabet == "espeak":
        return text.lstrip(_STRIP["espeak"])
    if alphabet == "arpabet":
        return text.upper().rstrip(_STRIP["arpabet"])
    if alphabet == "ipa":
        decomposed = unicodedata.normalize("NFD", text)
        kept = [c for c in decomposed if unicodedata.category(c) != "Mn" and c not in _STRIP["ipa"]]
        return unicodedata.normalize("NFC", "".join(kept))
    # X-SAMPA: drop "_x" diacritics and the marks above
    out, i = [], 0
    while i < len(text):
        if (text[i] == "_" and i + 1 < len(text)) or text.startswith(":\\", i):
            i += 2
        else:
            if text[i] not in _STRIP["xsampa"]:
                out.append(text[i])
            i += 1
    return "".join(out)


def _segment(text: str, table: dict[str, tuple[str, ...]]) -> list[str] | None:
    """Split `text` into the longest table symbols, or None if some piece is unknown."""
    longest = max(len(k) for k in table)
    pieces, i = [], 0
    while i < len(text):
        for size in range(min(longest, len(text) - i), 0, -1):
            if text[i : i + size] in table:
                pieces.append(text[i : i + size])
                i += size
                break
        else:
            return None
    return pieces


def _letter_class(text: str) -> str | None:
    """The class of the first letter `text` is built on: IPA letters are Latin or Greek
    letters modified for place and manner, and their Unicode names say which."""
    letters = _sets()["letters"]
    for char in unicodedata.normalize("NFKD", text):
        if char.lower() in letters:
            return letters[char.lower()]
        words = unicodedata.name(char, "").lower().split()
        if "letter" in words:
            for word in words[words.index("letter") + 1 :]:
                if word in letters:
                    return letters[word]
    return None


@lru_cache(maxsize=4096)
def phoneme_to_visemes(symbol: str, alphabet: str = "espeak") -> tuple[str, ...]:
    """All visemes `symbol` shows, in order: a glide gives several, a modifier none."""
    alphabet = normalize_alphabet(alphabet)
    if alphabet == "viseme":
        return (viseme_from_name(symbol),)
    table = phoneme_table(alphabet)
    if symbol in table:
        return table[symbol]
    key = _normalize(symbol, alphabet)
    if key in table:
        return table[key]
    pieces = _segment(key, table) if key else None
    if pieces:
        out: list[str] = []
        for piece in pieces:
            for viseme in table[piece]:
                if not out or out[-1] != viseme:
                    out.append(viseme)
        return tuple(out)
    guess = _letter_class(key or symbol) or "sil"
    if (alphabet, symbol) not in _warned:
        _warned.add((alphabet, symbol))
        log.warning("phoneme %r is not in the %s table; shown as '%s'", symbol, alphabet, guess)
    return (guess,)


@cache
def _name_tables() -> tuple[dict[str, str], ...]:
    """Canonical names by lower case, then Rhubarb, Azure (ids as text), Polly, Preston Blair."""
    sets_ = _sets()
    return (
        {v.lower(): v for v in VISEMES},
        sets_["rhubarb"]["from"],
        {str(k): v for k, v in sets_["azure"]["from"].items()},
        POLLY,
        sets_["preston_blair"]["from"],
    )


def viseme_from_name(name: str) -> str:
    """A viseme named in any set this module knows: canonical (any case), Rhubarb letter,
    Azure id, Polly symbol or Preston Blair shape; else one warning and "sil"."""
    if name in CANONICAL:
        return name
    text = str(name).strip()
    by_lower, *others = _name_tables()
    if text.lower() in by_lower:
        return by_lower[text.lower()]
    for table in others:
        if text in table:
            return table[text]
    if ("viseme", name) not in _warned:
        _warned.add(("viseme", name))
        log.warning("viseme %r is in no known viseme set; shown as 'sil'", name)
    return "sil"


def phoneme_to_viseme(symbol: str, alphabet: str = "espeak") -> str:
    """The main viseme of `symbol` (a glide's first part; "sil" for a bare modifier)."""
    visemes = phoneme_to_visemes(symbol, alphabet)
    return visemes[0] if visemes else "sil"


def is_known(symbol: str, alphabet: str = "espeak") -> bool:
    """True when a table maps `symbol` (directly, normalized or in pieces), with no guess."""
    alphabet = normalize_alphabet(alphabet)
    if alphabet == "viseme":
        return symbol in CANONICAL or symbol.lower() in _name_tables()[0]
    table = phoneme_table(alphabet)
    key = _normalize(symbol, alphabet)
    return symbol in table or key in table or bool(key and _segment(key, table))


def _canonical(name: str) -> str:
    if name not in CANONICAL:
        raise ValueError(f"'{name}' is not a canonical viseme (one of {', '.join(VISEMES)})")
    return name


def to_azure(name: str) -> int:
    return int(_sets()["azure"]["to"][_canonical(name)])


def from_azure(viseme_id: int) -> str:
    try:
        return _sets()["azure"]["from"][int(viseme_id)]
    except (KeyError, ValueError):
        raise ValueError(f"Azure viseme id must be 0-21, not {viseme_id!r}") from None


def to_rhubarb(name: str) -> str:
    return _sets()["rhubarb"]["to"][_canonical(name)]


def from_rhubarb(letter: str) -> str:
    try:
        return _sets()["rhubarb"]["from"][letter.strip().upper()]
    except KeyError:
        raise ValueError(f"Rhubarb mouth shape must be one of A-H or X, not {letter!r}") from None


def to_preston_blair(name: str) -> str:
    return _sets()["preston_blair"]["to"][_canonical(name)]


def from_preston_blair(shape: str) -> str:
    try:
        return _sets()["preston_blair"]["from"][shape.strip()]
    except KeyError:
        known = ", ".join(_sets()["preston_blair"]["from"])
        raise ValueError(f"Preston Blair shape must be one of {known}, not {shape!r}") from None


def from_polly(symbol: str) -> str:
    try:
        return POLLY[symbol.strip()]
    except KeyError:
        raise ValueError(f"Amazon Polly viseme must be one of {' '.join(POLLY)}, not {symbol!r}") from None


POLLY: dict[str, str] = dict(_sets()["polly"])
"""Amazon Polly viseme symbol -> canonical viseme."""
AZURE_IDS: tuple[int, ...] = tuple(range(22))
RHUBARB_SHAPES: tuple[str, ...] = ("A", "B", "C", "D", "E", "F", "G", "H", "X")
PRESTON_BLAIR_SHAPES: tuple[str, ...] = ("rest", "MBP", "FV", "etc", "L", "AI", "E", "O", "U", "WQ")
