"""Properties of the minimum hold, on random segment sequences."""

from __future__ import annotations

import itertools

from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.channels import VISEMES
from plugins.visemes.coarticulation import EPS, PROTECTED, Segment, hold, simplify

MIN_HOLD = 0.12

segment_lists = st.lists(
    st.tuples(st.sampled_from(VISEMES), st.floats(0.01, 0.4)),
    min_size=1,
    max_size=40,
)


def build(pairs: list[tuple[str, float]]) -> list[Segment]:
    out, t = [], 0.0
    for viseme, duration in pairs:
        out.append(Segment(viseme, t, t + duration))
        t += duration
    return out


@settings(max_examples=300, deadline=None)
@given(segment_lists)
def test_hold_keeps_time_and_closures_and_holds_the_rest(pairs: list[tuple[str, float]]) -> None:
    source = build(pairs)
    protected = [(s.start, s.end) for s in source if s.viseme in PROTECTED]
    out = hold([Segment(s.viseme, s.start, s.end) for s in source], MIN_HOLD)
    # the same stretch of time, contiguous, in order
    assert out[0].start == source[0].start and abs(out[-1].end - source[-1].end) < 1e-9
    for a, b in itertools.pairwise(out):
        assert abs(a.end - b.start) < 1e-9 and a.viseme != b.viseme
    # every closure still there, at its time (adjacent ones joined)
    for start, end in protected:
        assert any(s.viseme in PROTECTED and s.start <= start + 1e-9 and end <= s.end + 1e-9 for s in out)
    # what is short is a closure, or walled in by closures, or at the very end (no right neighbour)
    for i, s in enumerate(out):
        if s.viseme in PROTECTED or s.duration >= MIN_HOLD - EPS:
            continue
        neighbours = [out[j] for j in (i - 1, i + 1) if 0 <= j < len(out)]
        assert i == len(out) - 1 or all(n.viseme in PROTECTED for n in neighbours), (i, out)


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
