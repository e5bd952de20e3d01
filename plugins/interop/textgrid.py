"""Praat TextGrid (long and short text formats; UTF-8, UTF-16 with a BOM, or Latin-1).

Tiers are chosen by name: the last word of the name (so MFA's "speaker - phones"
counts) is phones/phone/phonemes/phoneme/segments/segment for phonemes,
words/word for words, visemes/viseme for canonical visemes, and point tiers give
marks (emotion markers as in common.mark_event). With no such names the interval
tier with the most labelled intervals is the phone tier and a tier with fewer,
longer labels the word tier. Empty labels and the aligners' silence labels
(sil, sp, spn, <sil>, #, _) are gaps, not phonemes. Bytes that are not UTF-8 are
read as ISO Latin-1, as Praat does. The alphabet is guessed: ARPAbet when every
label is an ARPAbet phone (stress digits allowed, as Montreal Forced Aligner
writes them) and one is clearly ARPAbet; IPA when a label is not ASCII; X-SAMPA
otherwise. A phone tier named with its alphabet in brackets, "phones (espeak)", says
it (the writer names it so; a bracket that names no alphabet, "phones (speaker 1)", is
ignored), and `alphabet=` overrides both.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from mimika.pipeline.api import (
    VISEMES,
    ConfigError,
    Emotion,
    Event,
    Mark,
    Phoneme,
    Transcript,
    Viseme,
    Word,
    check_media_seconds,
    events_end,
)
from mimika.pipeline.api import visemes as sets

from .alphabets import check_alphabet
from .common import (
    SpanT,
    check_order,
    check_span,
    clip_overlaps,
    emotion_mark_name,
    mark_event,
    read_text,
    sort_events,
    words_text,
    write_text_atomic,
)
from .praat_text import Cursor, quote, tokenize

PHONE_TIERS = ("phones", "phone", "phonemes", "phoneme", "segments", "segment")
WORD_TIERS = ("words", "word")
VISEME_TIERS = ("visemes", "viseme")
SILENCE = frozenset({"", "sil", "sp", "spn", "<sil>", "<sp>", "#", "_", "<eps>", "silence"})

ARPABET = frozenset(
    {
        "AA", "AE", "AH", "AO", "AW", "AX", "AXR", "AY", "B", "CH", "D", "DH", "DX", "EH", "EL",
        "EM", "EN", "ER", "EY", "F", "G", "HH", "IH", "IX", "IY", "JH", "K", "L", "M", "N", "NG",
        "NX", "OW", "OY", "P", "Q", "R", "S", "SH", "T", "TH", "UH", "UW", "UX", "V", "W", "WH",
        "Y", "Z", "ZH",
    }
)  # fmt: skip
_STRESS = re.compile(r"^([A-Z]+)[012]$")


@dataclass(frozen=True)
class Interval:
    start: float
    end: float
    text: str
    line: int


@dataclass(frozen=True)
class Tier:
    name: str
    is_interval: bool
    items: tuple[Interval, ...]
    """Points have start == end."""


def parse_textgrid(path: Path) -> tuple[float, float, list[Tier]]:
    """xmin, xmax and the tiers of a text TextGrid; every mistake names its line."""
    text = read_text(path, latin1_fallback=True)
    cur = Cursor(tokenize(text, path), path)
    file_type = cur.string('File type = "ooTextFile"')
    if file_type != "ooTextFile":
        raise ConfigError(
            f"{path}:1: file type is {file_type!r}; only Praat text files (ooTextFile) are read"
        )
    object_class = cur.string('Object class = "TextGrid"')
    if object_class != "TextGrid":
        raise ConfigError(f"{path}:{cur.line}: object class is {object_class!r}, not 'TextGrid'")
    xmin = cur.number("xmin")
    xmax = cur.number("xmax")
    check_media_seconds(xmax, f"{path}:{cur.line}", "xmax")
    tiers: list[Tier] = []
    if cur.peek_kind() is None:
        return xmin, xmax, tiers
    flag = cur.flag("<exists> or <absent>")
    if flag == "<absent>":
        return xmin, xmax, tiers
    if flag != "<exists>":
        raise ConfigError(f"{path}:{cur.line}: expected <exists> or <absent>, found {flag}")
    for _ in range(cur.count("the number of tiers")):
        tiers.append(_parse_tier(cur))
    return xmin, xmax, tiers


def _parse_tier(cur: Cursor) -> Tier:
    line = cur.line
    kind = cur.string('a tier class ("IntervalTier" or "TextTier")')
    if kind not in ("IntervalTier", "TextTier"):
        raise ConfigError(f"{cur.path}:{line}: unknown tier class {kind!r} (known: IntervalTier, TextTier)")
    name = cur.string("the tier's name")
    cur.number("the tier's xmin")
    cur.number("the tier's xmax")
    items: list[Interval] = []
    for _ in range(
        cur.count("the number of intervals" if kind == "IntervalTier" else "the number of points")
    ):
        line = cur.line
        if kind == "IntervalTier":
            start, end = cur.number("an interval's xmin"), cur.number("an interval's xmax")
            label = cur.string("an interval's text")
        else:
            start = end = cur.number("a point's time")
            label = cur.string("a point's mark")
        check_media_seconds(end, f"{cur.path}:{line}", "the interval" if start != end else "the point")
        items.append(Interval(start, end, label, line))
    return Tier(name, kind == "IntervalTier", tuple(items))


def _split_hint(name: str) -> tuple[str, str | None]:
    """ "phones (ipa)" -> ("phones", "ipa"): the writer names the alphabet this way."""
    name = name.rstrip()
    opening = name.rfind("(")
    if not name.endswith(")") or opening < 0 or ")" in name[opening:-1]:
        return name, None
    return name[:opening].rstrip(), name[opening + 1 : -1].strip()


def tier_alphabet(name: str) -> str | None:
    """The alphabet a tier's name declares, if it declares a known one (else None)."""
    hint = _split_hint(name)[1]
    if not hint:
        return None
    try:
        sets.normalize_alphabet(hint)
    except ValueError:
        return None  # "phones (speaker 1)": not an alphabet
    return hint


def _role(name: str) -> str | None:
    words = re.findall(r"[a-z]+", _split_hint(name)[0].lower())
    last = words[-1] if words else ""
    if last in PHONE_TIERS:
        return "phones"
    if last in WORD_TIERS:
        return "words"
    if last in VISEME_TIERS:
        return "visemes"
    return None


def _labels(tier: Tier) -> list[str]:
    return [item.text.strip() for item in tier.items if item.text.strip().lower() not in SILENCE]


def pick_tiers(tiers: list[Tier]) -> dict[str, Tier]:
    """Which interval tier is phones, words, visemes: by name, else guessed."""
    chosen: dict[str, Tier] = {}
    for tier in tiers:
        role = _role(tier.name) if tier.is_interval else None
        if role and role not in chosen:
            chosen[role] = tier
    if chosen:
        return chosen
    intervals = sorted(
        (t for t in tiers if t.is_interval and _labels(t)), key=lambda t: len(_labels(t)), reverse=True
    )
    if not intervals:
        return chosen

    def mean_length(tier: Tier) -> float:
        labels = _labels(tier)
        return sum(len(label) for label in labels) / len(labels)

    first = intervals[0]
    if len(intervals) == 1:
        chosen["phones" if mean_length(first) <= 3.0 else "words"] = first
        return chosen
    chosen["phones"] = first
    for tier in intervals[1:]:
        if len(_labels(tier)) < len(_labels(first)) and mean_length(tier) > mean_length(first):
            chosen["words"] = tier
            break
    return chosen


def guess_alphabet(symbols: list[str]) -> str:
    if not symbols:
        return "x-sampa"
    if any(not s.isascii() for s in symbols):
        return "ipa"
    bases = [m.group(1) if (m := _STRESS.match(s)) else s for s in symbols]
    if all(b in ARPABET for b in bases) and any(len(s) > 1 for s in symbols):
        return "arpabet"
    return "x-sampa"


def _spans(
    tier: Tier,
    path: Path,
    what: str,
    make: Callable[[Interval, str, str], SpanT],
    silence: frozenset[str] = SILENCE,
) -> list[SpanT]:
    events: list[SpanT] = []
    lines: list[str] = []
    previous: float | None = None
    for item in tier.items:
        where = f"{path}:{item.line}"
        if item.start < 0:
            raise ConfigError(f"{where}: {what} starts at a negative time ({item.start:g} s)")
        check_span(item.start, item.end, where)
        check_order(item.start, previous, where)
        previous = item.start
        label = item.text.strip()
        if label.lower() in silence:
            continue
        events.append(make(item, label, where))
        lines.append(where)
    return clip_overlaps(events, lines, path, what)


class TextGrid:
    """Reads and writes Praat TextGrids (`.TextGrid`); writes the long text format."""

    name = "textgrid"
    extensions: tuple[str, ...] = (".textgrid",)
    can_write = True

    def __init__(self, alphabet: str | None = None) -> None:
        self.alphabet = check_alphabet(alphabet, "textgrid alphabet") if alphabet else None

    def read(self, path: Path) -> Transcript:
        path = Path(path)
        xmin, xmax, tiers = parse_textgrid(path)
        if xmin < 0:
            raise ConfigError(f"{path}: xmin is negative ({xmin:g} s)")
        chosen = pick_tiers(tiers)
        if not chosen:
            names = ", ".join(repr(t.name) for t in tiers) or "none"
            raise ConfigError(
                f"{path}: no interval tier with labels to read (tiers: {names}); "
                f"name the phone tier one of {', '.join(PHONE_TIERS)}"
            )
        phone_tier = chosen.get("phones")
        alphabet = (
            self.alphabet
            or (tier_alphabet(phone_tier.name) if phone_tier else None)
            or guess_alphabet(_labels(phone_tier) if phone_tier else [])
        )
        events: list[Event] = []
        if phone_tier is not None:
            events += _spans(
                phone_tier, path, "phone", lambda it, s, w: Phoneme(it.start, it.end, s, alphabet)
            )
        if "visemes" in chosen:
            events += _spans(chosen["visemes"], path, "viseme", _viseme, frozenset({""}))
        text = ""
        if "words" in chosen:
            words = _spans(chosen["words"], path, "word", lambda it, s, w: Word(it.start, it.end, s))
            text, words = words_text(words)
            events += words
        for tier in tiers:
            if not tier.is_interval:
                events += _points(tier, path)
        duration = xmax if math.isfinite(xmax) and xmax >= events_end(events) else None
        return Transcript(
            events=sort_events(events), text=text, alphabet=alphabet, timing="recorded", duration=duration
        )

    def write(self, transcript: Transcript, path: Path) -> None:
        write_text_atomic(Path(path), format_textgrid(transcript))


def _viseme(item: Interval, label: str, where: str) -> Viseme:
    if label not in VISEMES:
        raise ConfigError(f"{where}: unknown viseme {label!r} (known: {', '.join(VISEMES)})")
    return Viseme(item.start, item.end, label)


def _points(tier: Tier, path: Path) -> list[Event]:
    out: list[Event] = []
    previous: float | None = None
    for item in tier.items:
        where = f"{path}:{item.line}"
        if item.start < 0:
            raise ConfigError(f"{where}: point at a negative time ({item.start:g} s)")
        check_order(item.start, previous, where)
        previous = item.start
        if item.text.strip():
            out.append(mark_event(item.start, item.text.strip(), where))
    return out


def format_textgrid(transcript: Transcript) -> str:
    """Long text format: tiers phones, words, visemes (those present) and a marks point tier."""
    events = transcript.events
    phones = [e for e in events if isinstance(e, Phoneme)]
    words = [e for e in events if isinstance(e, Word)]
    visemes = [e for e in events if isinstance(e, Viseme)]
    marks = [e for e in events if isinstance(e, (Mark, Emotion))]
    xmax = max(transcript.end_time(), events_end(events))
    tiers: list[tuple[str, list[str]]] = []
    for name, spans, label in (
        (f"phones ({_alphabet_of(transcript, phones)})", phones, lambda e: e.symbol),
        ("words", words, lambda e: e.text),
        ("visemes", visemes, lambda e: e.name),
    ):
        if spans:
            tiers.append((name, _interval_lines(spans, label, xmax)))
    if marks:
        tiers.append(("marks", _point_lines(marks)))
    out = [
        'File type = "ooTextFile"',
        'Object class = "TextGrid"',
        "",
        "xmin = 0",
        f"xmax = {xmax!r}",
        "tiers? <exists>",
        f"size = {len(tiers)}",
        "item []:",
    ]
    for number, (name, body) in enumerate(tiers, 1):
        interval = name != "marks"
        out += [
            f"    item [{number}]:",
            f'        class = "{"IntervalTier" if interval else "TextTier"}"',
            f"        name = {quote(name)}",
            "        xmin = 0",
            f"        xmax = {xmax!r}",
            *body,
        ]
    return "\n".join(out) + "\n"


def _alphabet_of(transcript: Transcript, phones: list[Phoneme]) -> str:
    """The phonemes' alphabet (their own, when they agree), for the phone tier's name."""
    alphabets = {p.alphabet for p in phones if p.alphabet}
    return alphabets.pop() if len(alphabets) == 1 else transcript.alphabet


def _interval_lines(spans: list, label, xmax: float) -> list[str]:
    """Intervals must tile xmin..xmax: gaps become empty intervals, overlaps are cut."""
    cells: list[tuple[float, float, str]] = []
    t = 0.0
    for event in sorted(spans, key=lambda e: e.start):
        start = max(event.start, t)
        end = max(event.end, start)
        if start > t:
            cells.append((t, start, ""))
        if end > start:
            cells.append((start, end, label(event)))
            t = end
    if xmax > t or not cells:
        cells.append((t, max(xmax, t), ""))
    lines = [f"        intervals: size = {len(cells)}"]
    for i, (start, end, text) in enumerate(cells, 1):
        lines += [
            f"        intervals [{i}]:",
            f"            xmin = {start!r}",
            f"            xmax = {end!r}",
            f"            text = {quote(text)}",
        ]
    return lines


def _point_lines(marks: list) -> list[str]:
    lines = [f"        points: size = {len(marks)}"]
    for i, event in enumerate(sorted(marks, key=lambda e: e.start), 1):
        name = emotion_mark_name(event) if isinstance(event, Emotion) else event.name
        lines += [
            f"        points [{i}]:",
            f"            number = {event.start!r}",
            f"            mark = {quote(name)}",
        ]
    return lines
