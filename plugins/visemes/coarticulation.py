"""Coarticulation: timed viseme segments in, per-viseme weight curves out.

Two models, chosen by the profile:
- `linear`, the paper's morphing: each segment is a mouth state held over its core,
  and the face moves linearly from one state to the next;
- `dominance`, Cohen and Massaro: each segment has a dominance that is flat over the
  segment and decays before and after it, D = alpha * exp(-theta * d^c) with d the
  distance from the segment; a viseme's weight is its share sum(D_v) / sum(D).

Blending never deletes a shape. After either model, constraints (`constrain`) make
every segment show:
- each viseme has a deformability (dominance.yaml): how far its neighbours may pull
  it from its target. At its segment's centre a viseme keeps at least
  1 - deformability of its weight, whatever the neighbours;
- bilabials and labiodentals (PP, FF) resist fully (Cosi's "resistance"): they reach
  `closure` over at least `closure_time` seconds centred on their segment, reaching
  into the neighbours' time when the segment is shorter (espeak's /p/ lasts 33 ms);
- "weak" segments (/h/, a schwa between consonants) are the documented exceptions:
  phonetics gives them their neighbours' shape, so their dominance is scaled down
  and they get no floor.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import yaml

from mimika.pipeline.api import VISEMES

INDEX = {name: i for i, name in enumerate(VISEMES)}
PROTECTED = frozenset({"PP", "FF"})
"""Visemes whose closure must show however short they are and whatever surrounds them."""
VOWELS = frozenset({"aa", "E", "ih", "oh", "ou"})
"""Visemes of vowels and glides; the rest but silence are consonants."""
CLOSURE_EDGE = 0.02
"""PP/FF close this far inside a segment long enough to keep `closure_time` closed."""
RAMP = 0.02
"""Constraint floors ease in and out over this long (s), outside their closed span."""
TARGET_EDGE = 0.25
"""A deformability floor is full over the middle half of its segment, eased to its edges."""
WEAK_FACTOR = 0.2
"""Dominance of a weak segment (/h/, schwa between consonants) relative to its viseme's."""
MIN_SHOWN = 0.035
"""Every segment's floor is full over at least this long about its centre: longer than a
30 fps frame period, so a frame samples every shape however short its sound."""
MIN_VOWEL = 0.03
"""Vowels this long or longer show however fast the speech (closures yield to them)."""
MIN_CLOSED = 0.04
"""Fast speech: a closure shortens to no less than this (a 30 fps frame still sees it)."""
WINDOW_GAP = 0.01
"""Two different closures back to back keep this much time between them to move."""
REACH_FACTOR = 3.0
"""Dominance is cut to 0 beyond this many widths from its segment (exp(-9) for c=2)."""


@dataclass
class Segment:
    """One mouth shape from `start` to `end` (audio time, seconds)."""

    viseme: str
    start: float
    end: float
    kind: str = ""
    """"h" or "schwa" for the phonemes that may take their neighbours' shape."""
    weak: bool = False
    """Takes its neighbours' shape (an /h/, or a schwa found between consonants)."""
    earliest: float = -math.inf
    """No constraint reaches before this (the media start, or keys already written)."""
    offglide: bool = False
    """A glide's later shape (the ou of aU): the nucleus before it carries the vowel."""

    @property
    def duration(self) -> float:
        return self.end - self.start

    @property
    def centre(self) -> float:
        return 0.5 * (self.start + self.end)


def is_consonant(viseme: str) -> bool:
    return viseme != "sil" and viseme not in VOWELS


@dataclass(frozen=True)
class Dominance:
    magnitude: float
    before: float
    """Rate multiplier of the anticipatory side (1: falls to 5% at `anticipation`)."""
    after: float
    """Rate multiplier of the carry-over side (1: falls to 5% at `release`)."""
    exponent: float
    deformability: float = 0.5
    """0: always reaches its target; 1: may take its neighbours' shape entirely."""
    quiet: float = 1.0
    loud: float = 1.0
    """The least and most the voice's level scales this viseme's weight (1, 1: not at all)."""
    lead: float = 0.0
    """Seconds this viseme leads its sound beyond the mapper's `lead` (negative: less)."""


@lru_cache(maxsize=1)
def _dominance_yaml() -> dict:
    """dominance.yaml, read once for the three tables below."""
    with open(Path(__file__).parent / "dominance.yaml", encoding="utf-8") as handle:
        return yaml.safe_load(handle)


@lru_cache(maxsize=1)
def dominance_table() -> dict[str, Dominance]:
    raw = _dominance_yaml()
    default = raw["default"]
    table = {}
    for name in VISEMES:
        entry = {**default, **(raw.get("visemes", {}).get(name) or {})}
        table[name] = Dominance(**{k: float(v) for k, v in entry.items()})
    return table


@lru_cache(maxsize=1)
def transparent_symbols() -> dict[str, dict[str, frozenset[str]]]:
    """kind ("h", "schwa") -> alphabet -> symbols, from dominance.yaml's `transparent`."""
    raw = _dominance_yaml()
    return {
        kind: {alphabet: frozenset(str(s) for s in symbols) for alphabet, symbols in by_alphabet.items()}
        for kind, by_alphabet in raw["transparent"].items()
    }


@lru_cache(maxsize=1)
def stop_symbols() -> dict[str, frozenset[str]]:
    """alphabet -> the symbols of stops and affricates, from dominance.yaml's `stops`."""
    stops = _dominance_yaml()["stops"]
    return {alphabet: frozenset(str(s) for s in symbols) for alphabet, symbols in stops.items()}


def with_overrides(overrides: dict[str, dict[str, float]]) -> dict[str, Dominance]:
    """The YAML table with a profile's per-viseme changes ({"PP": {"magnitude": 1.2}})."""
    table = dict(dominance_table())
    for name, fields in overrides.items():
        changed = {k: float(v) for k, v in fields.items() if v is not None}
        table[name] = Dominance(**{**table[name].__dict__, **changed})
    return table


def join_equal(segments: Sequence[Segment], frozen: int = 0) -> list[Segment]:
    """Adjacent segments of one viseme (and weakness) as one; the first `frozen` stay as they are."""
    out: list[Segment] = []
    for i, seg in enumerate(segments):
        last = out[-1] if out else None
        if (
            last is not None
            and i > frozen
            and len(out) > frozen
            and (last.viseme, last.weak) == (seg.viseme, seg.weak)
        ):
            last.end = max(last.end, seg.end)
        else:
            out.append(seg if i < frozen else dataclasses.replace(seg))
    return out


def reach(anticipation: float, release: float) -> float:
    """How far a segment's dominance extends beyond it (either side)."""
    return REACH_FACTOR * max(anticipation, release)


def dominance_weights(
    segments: Sequence[Segment],
    times: np.ndarray,
    anticipation: float,
    release: float,
    table: dict[str, Dominance] | None = None,
) -> np.ndarray:
    """Weights (len(times), 15), rows summing to 1, from Cohen-Massaro dominance."""
    table = table or dominance_table()
    total = np.zeros((len(times), len(VISEMES)))
    span = reach(anticipation, release)
    log20 = math.log(20.0)
    for seg in segments:
        if seg.end + span < times[0] or seg.start - span > times[-1]:
            continue
        dom = table[seg.viseme]
        c = dom.exponent
        before = np.clip(seg.start - times, 0.0, None)
        after = np.clip(times - seg.end, 0.0, None)
        theta_b = dom.before * log20 / anticipation**c
        theta_a = dom.after * log20 / release**c
        magnitude = dom.magnitude * (WEAK_FACTOR if seg.weak else 1.0)
        d = magnitude * np.exp(-theta_b * before**c - theta_a * after**c)
        d[(before > span) | (after > span)] = 0.0
        total[:, INDEX[seg.viseme]] += d
    sums = total.sum(axis=1, keepdims=True)
    weights = np.divide(total, sums, out=np.zeros_like(total), where=sums > 0)
    weights[sums[:, 0] <= 0, INDEX["sil"]] = 1.0
    return weights


def linear_weights(segments: Sequence[Segment], times: np.ndarray, transition: float) -> np.ndarray:
    """The paper's morphing: full state over each segment's core, linear between states
    (a weak segment has no state of its own: the face moves through it)."""
    weights = np.zeros((len(times), len(VISEMES)))
    knots_t: list[float] = []
    knots_v: list[int] = []
    for seg in segments:
        if seg.weak:
            continue
        ramp = min(0.5 * transition, 0.5 * seg.duration)
        for t in (seg.start + ramp, seg.end - ramp):
            if knots_t and t <= knots_t[-1]:
                t = knots_t[-1] + 1e-6
            knots_t.append(t)
            knots_v.append(INDEX[seg.viseme])
    if not knots_t:
        weights[:, INDEX["sil"]] = 1.0
        return weights
    kt = np.asarray(knots_t)
    for channel in set(knots_v):
        values = np.asarray([1.0 if v == channel else 0.0 for v in knots_v])
        weights[:, channel] = np.interp(times, kt, values)
    return weights


@dataclass
class Window:
    """Where a PP or FF is held at `closure`, from `start` to `end` (s)."""

    viseme: str
    start: float
    end: float
    segment: Segment


def closure_windows(segments: Sequence[Segment], closure_time: float) -> list[Window]:
    """Each PP/FF segment's closed span: the segment less CLOSURE_EDGE each side, widened to
    `closure_time` about its centre when shorter. Two different closures that would overlap
    ("top five") meet between their segments, WINDOW_GAP apart, each keeping `closure_time`
    by reaching away from the other. A closure never starts before its segment's `earliest`
    (a /p/ at the media start closes from there, for `closure_time`)."""
    out = []
    for seg in segments:
        if seg.viseme in PROTECTED and seg.duration > 0:
            half = max(0.5 * seg.duration - CLOSURE_EDGE, 0.5 * closure_time)
            out.append(Window(seg.viseme, seg.centre - half, seg.centre + half, seg))
    for a, b in itertools.pairwise(out):
        if a.viseme == b.viseme or a.end + WINDOW_GAP <= b.start:
            continue
        middle = 0.5 * (a.segment.end + b.segment.start)
        a.end = middle - 0.5 * WINDOW_GAP
        a.start = min(a.start, a.end - closure_time)
        b.start = middle + 0.5 * WINDOW_GAP
        b.end = max(b.end, b.start + closure_time)
    for w in out:
        if w.start < w.segment.earliest:
            w.start = w.segment.earliest
            w.end = max(w.end, w.start + closure_time)
    _yield_to_vowels(out, segments)
    return out


def shown_span(seg: Segment) -> tuple[float, float]:
    """Where a segment's floor is full: the middle of its segment, at least MIN_SHOWN long,
    and for a stop from just after its closure on (the tongue is there while it is silent)."""
    half = max((0.5 - TARGET_EDGE) * seg.duration, 0.5 * MIN_SHOWN)
    lo = seg.centre - half
    if seg.kind == "stop":  # held from its closure (where its segment starts) through its release
        lo = min(lo, seg.start + min(TARGET_EDGE * seg.duration, RAMP))
    return lo, seg.centre + half


def _yield_to_vowels(windows: list[Window], segments: Sequence[Segment]) -> None:
    """Fast speech: where the closures either side of a vowel of MIN_VOWEL or more leave it
    less than MIN_SHOWN (plus half a RAMP each side) to show, they shorten, to MIN_CLOSED
    at the least ("My brother" at 230 words a minute: the aI between m and b)."""
    by_segment = {id(w.segment): w for w in windows}
    for i, seg in enumerate(segments):
        if seg.viseme not in VOWELS or seg.weak or seg.duration < MIN_VOWEL:
            continue
        before = by_segment.get(id(segments[i - 1])) if i > 0 else None
        after = by_segment.get(id(segments[i + 1])) if i + 1 < len(segments) else None
        lo, hi = seg.centre - 0.5 * MIN_SHOWN - 0.5 * RAMP, seg.centre + 0.5 * MIN_SHOWN + 0.5 * RAMP
        if before is not None and before.end > lo:
            before.end = max(lo, before.start + MIN_CLOSED)
        if after is not None and after.start < hi:
            after.start = min(hi, after.end - MIN_CLOSED)


def _ease(x: np.ndarray) -> np.ndarray:
    """0 at x <= 0, 1 at x >= 1, a half cosine between."""
    return 0.5 - 0.5 * np.cos(math.pi * np.clip(x, 0.0, 1.0))


def _raise(weights: np.ndarray, channel: int, floor: np.ndarray) -> None:
    """Lift one channel to `floor` where it is lower, scaling the others to keep the sum."""
    rows = np.nonzero(floor > weights[:, channel])[0]
    if len(rows) == 0:
        return
    old = weights[rows, channel]
    new = floor[rows]
    rest = 1.0 - old
    scale = np.divide(1.0 - new, rest, out=np.zeros_like(rest), where=rest > 1e-12)
    weights[rows] *= scale[:, None]
    weights[rows, channel] = new


def constrain(
    weights: np.ndarray,
    segments: Sequence[Segment],
    times: np.ndarray,
    closure: float,
    closure_time: float,
    table: dict[str, Dominance] | None = None,
) -> np.ndarray:
    """Every segment shows: its viseme keeps 1 - deformability at its centre, and PP/FF
    reach `closure` over their windows (last, so a closure wins over any neighbour)."""
    table = table or dominance_table()
    floors = []
    # vowels' floors last among the deformable: where a consonant's floor (led further,
    # DD's own lead) overlaps a fast vowel's, the vowel keeps its shape
    for seg in sorted(segments, key=lambda s: s.viseme in VOWELS):
        level = 1.0 - table[seg.viseme].deformability
        if seg.weak or seg.viseme == "sil" or seg.viseme in PROTECTED or level <= 0 or seg.duration <= 0:
            continue
        lo, hi = shown_span(seg)
        edge = TARGET_EDGE * seg.duration
        near = (times > lo - edge) & (times < hi + edge)
        if near.any():
            x = (edge - np.maximum(lo - times, times - hi)) / edge
            full = (times >= lo) & (times <= hi)
            floors.append((INDEX[seg.viseme], np.where(near, level * _ease(x), 0.0), full))
    # the eased edges first, then the full spans: a neighbour's edge never pulls a shape
    # from where it is full ("Good" at 260 wpm: the /g/'s 17 ms against the vowel's edge)
    for channel, floor, full in floors:
        _raise(weights, channel, np.where(full, 0.0, floor))
    for channel, floor, full in floors:
        _raise(weights, channel, np.where(full, floor, 0.0))
    windows = closure_windows(segments, closure_time)
    for w in windows:
        distance = np.maximum(w.start - times, times - w.end)
        floor = closure * _ease(1.0 - np.maximum(distance, 0.0) / RAMP)
        for other in windows:
            if other.viseme != w.viseme:  # inside another closure, this one's ramp gives way
                floor[(times >= other.start) & (times <= other.end)] = 0.0
        _raise(weights, INDEX[w.viseme], floor)
    return weights


SIMPLIFY_SPAN = 256
"""Most samples between two keys: each new sample re-checks the whole span, so an unbounded
span made a long, slowly moving segment quadratic (a 3-line file of 120 s took 30 s to map)."""


def simplify(times: Sequence[float], values: Sequence[float], tolerance: float = 1e-3) -> list[int]:
    """Indices of the samples to keep so that linear interpolation between them stays
    within `tolerance` of every sample (greedy: each kept key reaches as far as it can).
    Plain Python: batches are a few dozen samples, where numpy's call overhead dominates."""
    n = len(values)
    if n <= 2:
        return list(range(n))
    first = values[0]
    if all(abs(v - first) <= tolerance for v in values):
        return [0, n - 1]
    keep = [0]
    anchor = 0
    for i in range(2, n):
        if i - anchor > SIMPLIFY_SPAN:  # a key at least this often keeps the search linear
            anchor = i - 1
            keep.append(anchor)
            continue
        t0, v0, t1, v1 = times[anchor], values[anchor], times[i], values[i]
        slope = (v1 - v0) / (t1 - t0) if t1 > t0 else 0.0
        for j in range(anchor + 1, i):
            if abs(values[j] - (v0 + slope * (times[j] - t0))) > tolerance:
                anchor = i - 1
                keep.append(anchor)
                break
    keep.append(n - 1)
    return keep
