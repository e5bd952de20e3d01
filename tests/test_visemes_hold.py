"""Properties of the coarticulation constraints (they replace the old minimum hold, which
merged short shapes away), on random segment sequences."""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mimika.pipeline.channels import VISEMES
from mimika.plugins.visemes.coarticulation import (
    INDEX,
    MIN_CLOSED,
    MIN_VOWEL,
    PROTECTED,
    VOWELS,
    Segment,
    closure_windows,
    constrain,
    dominance_table,
    dominance_weights,
    join_equal,
    simplify,
)

CLOSURE, CLOSURE_TIME = 0.97, 0.045

segment_lists = st.lists(
    st.tuples(st.sampled_from(VISEMES), st.floats(0.02, 0.3)),
    min_size=1,
    max_size=30,
)


def build(pairs: list[tuple[str, float]]) -> list[Segment]:
    out, t = [Segment("sil", 0.0, 0.3)], 0.3
    for viseme, duration in pairs:
        out.append(Segment(viseme, t, t + duration))
        t += duration
    out.append(Segment("sil", t, t + 0.3))
    return join_equal(out)


def weights_of(segments: list[Segment], times: np.ndarray) -> np.ndarray:
    raw = dominance_weights(segments, times, 0.045, 0.06)
    return constrain(raw, segments, times, CLOSURE, CLOSURE_TIME)


@settings(max_examples=150, deadline=None)
@given(segment_lists)
def test_every_shape_shows_and_every_closure_holds(pairs: list[tuple[str, float]]) -> None:
    segments = build(pairs)
    times = np.arange(0.0, segments[-1].end, 0.001)
    weights = weights_of(segments, times)
    assert weights.min() >= -1e-9 and np.abs(weights.sum(axis=1) - 1.0).max() < 1e-9
    windows = closure_windows(segments, CLOSURE_TIME)
    table = dominance_table()
    for seg in segments:
        column = weights[:, INDEX[seg.viseme]]
        if seg.viseme in PROTECTED:
            continue
        if seg.viseme != "sil":
            inside = (times > seg.start) & (times < seg.end)
            blocked = np.zeros_like(inside)
            for w in windows:  # a closure may cover a short shape between two of them
                blocked |= (times >= w.start - 0.02) & (times <= w.end + 0.02)
            if (inside & ~blocked).any():
                assert column[inside].max() >= 1.0 - table[seg.viseme].deformability - 0.02, seg
    for w in windows:
        held = weights[(times >= w.start) & (times <= w.end), INDEX[w.viseme]]
        k = next(i for i, seg in enumerate(segments) if seg is w.segment)
        beside = [segments[j] for j in (k - 1, k + 1) if 0 <= j < len(segments)]
        yields = any(b.viseme in VOWELS and b.duration >= MIN_VOWEL for b in beside)  # fast speech
        assert w.end - w.start >= (MIN_CLOSED if yields else CLOSURE_TIME) - 1e-9, w
        assert held.min() >= CLOSURE - 1e-9, w
    for seg in segments:  # however fast, a vowel of MIN_VOWEL shows at its centre
        if seg.viseme in VOWELS and seg.duration >= MIN_VOWEL:
            centre = int(np.argmin(np.abs(times - seg.centre)))
            assert weights[centre, INDEX[seg.viseme]] >= 0.5, seg
    for a, b in itertools.pairwise(windows):  # different closures never overlap
        assert a.viseme == b.viseme or a.end < b.start, (a, b)


@settings(max_examples=100, deadline=None)
@given(st.floats(0.01, 0.2))
def test_a_short_closure_is_centred_on_its_segment(duration: float) -> None:
    segments = [Segment("sil", 0.0, 0.3), Segment("aa", 0.3, 0.5), Segment("PP", 0.5, 0.5 + duration)]
    segments += [Segment("ou", 0.5 + duration, 0.7 + duration), Segment("sil", 0.7 + duration, 1.2)]
    (window,) = closure_windows(segments, CLOSURE_TIME)
    assert abs(0.5 * (window.start + window.end) - (0.5 + 0.5 * duration)) < 1e-9
    assert window.end - window.start >= CLOSURE_TIME - 1e-9


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=2, max_size=60))
def test_simplify_stays_within_tolerance(values: list[float]) -> None:
    times = [0.01 * i for i in range(len(values))]
    keep = simplify(times, values, 1e-3)
    assert keep[0] == 0 and keep[-1] == len(values) - 1
    for a, b in itertools.pairwise(keep):
        for j in range(a + 1, b):
            line = values[a] + (values[b] - values[a]) * (times[j] - times[a]) / (times[b] - times[a])
            assert abs(values[j] - line) <= 1e-3 + 1e-12
