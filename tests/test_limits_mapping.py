"""Work sized by a transcript's length stays linear in it: a three-line file that spans
an hour must not take hours to map (issue 12, item 1)."""

from __future__ import annotations

import itertools
import time

from mimika.plugins.visemes.coarticulation import SIMPLIFY_SPAN, simplify


def test_simplify_keys_a_long_ramp_at_least_every_span():
    n = 10 * SIMPLIFY_SPAN
    times = [0.01 * i for i in range(n)]
    values = [i / n for i in range(n)]  # a straight line: one segment would do, and cost n**2 / 2
    keep = simplify(times, values, 1e-3)
    assert keep[0] == 0 and keep[-1] == n - 1
    assert max(b - a for a, b in itertools.pairwise(keep)) <= SIMPLIFY_SPAN
    assert len(keep) <= n // (SIMPLIFY_SPAN - 1) + 2


def test_a_three_line_file_of_five_minutes_maps_in_seconds_not_minutes(tmp_path):
    """CPU time of this process, so other work on the machine does not count; the quadratic
    search took 30 s for 120 s of media (about 2.5 minutes for 300 s), now a few seconds."""
    from mimika.pipeline.transcript import load_transcript
    from mimika.plugins.interop import builtin_formats
    from mimika.plugins.interop.export import map_transcript

    path = tmp_path / "long.tsv"
    path.write_text("0.00\tX\n0.09\tC\n300.0\tX\n")
    transcript = load_transcript(path, builtin_formats())
    started = time.process_time()
    track = map_transcript(transcript, None)
    assert time.process_time() - started < 60
    assert track.value("E", 150.0) > 0.5  # Rhubarb's C is the viseme E, held to the end
