"""Coarticulation: timed viseme segments in, per-viseme weight curves out.

Two models, chosen by the profile:
- `linear`, the paper's morphing: each segment is a mouth state held over its core,
  and the face moves linearly from one state to the next;
- `dominance`, Cohen and Massaro: each segment has a dominance that is flat over the
  segment and decays before and after it, D = alpha * exp(-theta * d^c) with d the
  distance from the segment; a viseme's weight is its share sum(D_v) / sum(D).
  Bilabials and labiodentals resist coarticulation (Cosi's "resistance"): at their
  centre their weight is raised to `closure` whatever the neighbours.
Before either, `hold` merges segments shorter than a minimum hold into a
neighbour, which is what keeps continuous speech near 7 mouth changes a second.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import yaml

from pipeline.channels import VISEMES

INDEX = {name: i for i, name in enumerate(VISEMES)}
PROTECTED = frozenset({"PP", "FF"})
"""Visemes whose closure must show however short they are and whatever surrounds them."""
EPS = 1e-6
"""Durations within this of the minimum hold count as held (float rounding)."""
CLOSURE_EDGE = 0.02
"""PP/FF reach full closure this far inside their segment (a quarter of it, if shorter)."""
REACH_FACTOR = 3.0
"""Dominance is cut to 0 beyond this many widths from its segment (exp(-9) for c=2)."""


@dataclass
class Segment:
    """One mouth shape from `start` to `end` (audio time, seconds)."""

    viseme: str
    start: float
    end: float

    @property
    def duration(self) -> float:
        return self.end - self.start

    @property
    def centre(self) -> float:
        return 0.5 * (self.start + self.end)


@dataclass(frozen=True)
class Dominance:
    magnitude: float
    before: float
    """Rate multiplier of the anticipatory side (1: falls to 5% at `anticipation`)."""
    after: float
    """Rate multiplier of the carry-over side (1: falls to 5% at `release`)."""
    exponent: float


@lru_cache(maxsize=1)
def dominance_table() -> dict[str, Dominance]:
    with open(Path(__file__).parent / "dominance.yaml", encoding="utf-8") as handle:
        raw = yaml.safe_load(handle)
    default = raw["default"]
    table = {}
    for name in VISEMES:
        entry = {**default, **(raw.get("visemes", {}).get(name) or {})}
        table[name] = Dominance(
            float(entry["magnitude"]), float(entry["before"]), float(entry["after"]), float(entry["exponent"])
        )
    return table


def with_overrides(overrides: dict[str, dict[str, float]]) -> dict[str, Dominance]:
    """The YAML table with a profile's per-viseme changes ({"PP": {"magnitude": 1.2}})."""
    table = dict(dominance_table())
    for name, fields in overrides.items():
        changed = {k: float(v) for k, v in fields.items() if v is not None}
        table[name] = Dominance(**{**table[name].__dict__, **changed})
    return table


def hold(
    segments: list[Segment],
    min_hold: float,
    frozen: int = 0,
    horizon: float = math.inf,
    table: dict[str, Dominance] | None = None,
) -> list[Segment]:
    """Hold each segment for at least `min_hold`, least visible first (duration times
    dominance magnitude): by time its neighbours can spare, else by merging it into
    a neighbour, the merged segment showing the more visible shape of the two.

    The first `frozen` segments are already written and stay as they are; a segment
    reaching `horizon` is not merged yet (its right neighbour may still come).
    Protected visemes (PP, FF) are never merged away nor grown; silence takes a
    short segment only when nothing else can. Adjacent equal visemes are joined.
    """
    out = _join_equal(segments, frozen)
    if min_hold <= 0:
        return out
    table = table or dominance_table()

    def salience(seg: Segment) -> float:
        return seg.duration * table[seg.viseme].magnitude

    stuck: set[tuple[str, float, float]] = set()  # segments with only frozen or protected neighbours
    while True:
        best = -1
        for i in range(frozen, len(out)):
            seg = out[i]
            if seg.viseme in PROTECTED or seg.duration >= min_hold - EPS or seg.end >= horizon:
                continue
            if (seg.viseme, seg.start, seg.end) in stuck:
                continue
            if best < 0 or salience(seg) < salience(out[best]):
                best = i
        if best < 0:
            return out
        if _lend(out, best, frozen, min_hold):
            continue
        target = _absorber(out, best, frozen)
        if target is None:
            stuck.add((out[best].viseme, out[best].start, out[best].end))  # /b/ vowel /f/: stays short
            continue
        seg, other = out[best], out[target]
        if other.viseme != "sil" and salience(seg) > salience(other):
            other.viseme = seg.viseme  # the more visible shape of the two stays
        other.start, other.end = min(other.start, seg.start), max(other.end, seg.end)
        del out[best]
        out = _join_equal(out, frozen)


def _lend(out: list[Segment], i: int, frozen: int, min_hold: float) -> bool:
    """Hold segment i for `min_hold` by taking time from neighbours that can spare it,
    the earlier one first (a mouth slightly early is seen as in sync; late is not)."""
    seg = out[i]
    need = min_hold - seg.duration
    left = out[i - 1] if i - 1 >= frozen and out[i - 1].viseme not in PROTECTED else None
    right = out[i + 1] if i + 1 < len(out) and out[i + 1].viseme not in PROTECTED else None
    spare_l = max(0.0, left.duration - min_hold) if left else 0.0
    spare_r = max(0.0, right.duration - min_hold) if right else 0.0
    if spare_l + spare_r < need:
        return False
    take = min(need, spare_l)
    if left is not None and take > 0:
        left.end -= take
        seg.start -= take
    if right is not None and need - take > 0:
        right.start += need - take
        seg.end += need - take
    return True


def _absorber(out: list[Segment], i: int, frozen: int) -> int | None:
    """The neighbour that takes over segment i: not frozen, not protected, the shorter."""
    candidates = [j for j in (i - 1, i + 1) if frozen <= j < len(out) and out[j].viseme not in PROTECTED]
    if not candidates:
        return None
    return min(candidates, key=lambda j: (out[j].viseme == "sil", out[j].duration, j))


def _join_equal(segments: list[Segment], frozen: int) -> list[Segment]:
    out: list[Segment] = []
    for i, seg in enumerate(segments):
        if out and i > frozen and len(out) > frozen and out[-1].viseme == seg.viseme:
            out[-1].end = max(out[-1].end, seg.end)
        else:
            out.append(seg if i < frozen else Segment(seg.viseme, seg.start, seg.end))
    return out


def reach(anticipation: float, release: float) -> float:
    """How far a segment's dominance extends beyond it (either side)."""
    return REACH_FACTOR * max(anticipation, release)


def dominance_weights(
    segments: Sequence[Segment],
    times: np.ndarray,
    anticipation: float,
    release: float,
    closure: float,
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
        d = dom.magnitude * np.exp(-theta_b * before**c - theta_a * after**c)
        d[(before > span) | (after > span)] = 0.0
        total[:, INDEX[seg.viseme]] += d
    sums = total.sum(axis=1, keepdims=True)
    weights = np.divide(total, sums, out=np.zeros_like(total), where=sums > 0)
    weights[sums[:, 0] <= 0, INDEX["sil"]] = 1.0
    return _resist(weights, segments, times, closure)


def linear_weights(
    segments: Sequence[Segment], times: np.ndarray, transition: float, closure: float
) -> np.ndarray:
    """The paper's morphing: full state over each segment's core, linear between states."""
    weights = np.zeros((len(times), len(VISEMES)))
    knots_t: list[float] = []
    knots_v: list[int] = []
    for seg in segments:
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
    return _resist(weights, segments, times, closure)


def _resist(
    weights: np.ndarray, segments: Sequence[Segment], times: np.ndarray, closure: float
) -> np.ndarray:
    """Raise PP/FF to `closure` inside their segment (tapering at its edges), rescale the rest."""
    for seg in segments:
        if seg.viseme not in PROTECTED or seg.duration <= 0:
            continue
        edge = min(CLOSURE_EDGE, 0.25 * seg.duration)
        inside = (times > seg.start) & (times < seg.end)
        if not inside.any():
            continue
        x = np.minimum(times[inside] - seg.start, seg.end - times[inside]) / edge
        floor = closure * np.where(x >= 1.0, 1.0, 0.5 - 0.5 * np.cos(math.pi * np.clip(x, 0.0, 1.0)))
        rows = weights[inside]
        k = INDEX[seg.viseme]
        old = rows[:, k].copy()
        new = np.maximum(old, floor)
        rest = 1.0 - old
        scale = np.divide(1.0 - new, rest, out=np.zeros_like(rest), where=rest > 1e-12)
        rows *= scale[:, None]
        rows[:, k] = new
        weights[inside] = rows
    return weights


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
        t0, v0, t1, v1 = times[anchor], values[anchor], times[i], values[i]
        slope = (v1 - v0) / (t1 - t0) if t1 > t0 else 0.0
        for j in range(anchor + 1, i):
            if abs(values[j] - (v0 + slope * (times[j] - t0))) > tolerance:
                anchor = i - 1
                keep.append(anchor)
                break
    keep.append(n - 1)
    return keep
