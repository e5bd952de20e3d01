"""The fitting's smoothness over the control points' spacing (plugins/nurbs/fitting.py): the
fitted face's targets are smoothed so, and their cheeks no longer crease where the knots
bunch for the nostrils (issue 26, item 7; tools/crease.py measures it)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mimika.plugins.nurbs.fitting import _d2, _d2_metric, _d2_metric_adjoint, greville_steps

ROOT = Path(__file__).resolve().parents[1]


def test_the_metric_second_differences_are_the_plain_ones_on_even_knots_and_have_their_adjoint() -> None:
    rng = np.random.default_rng(3)
    c = rng.normal(size=(7, 9, 3))
    even_u, even_v = np.ones(6), np.ones(8)
    for mine, plain in zip(_d2_metric(c, even_u, even_v), _d2(c), strict=True):
        np.testing.assert_allclose(mine, plain)
    ru, rv = rng.uniform(0.3, 1.7, 6), rng.uniform(0.3, 1.7, 8)
    parts = _d2_metric(c, ru, rv)
    y = [rng.normal(size=p.shape) for p in parts]
    weights = (1.0, 1.0, 2.0)  # as _d2_adjoint weighs the cross term
    forward = sum(w * float(np.sum(p * q)) for w, p, q in zip(weights, parts, y, strict=True))
    back = float(np.sum(c * _d2_metric_adjoint(y, ru, rv, c.shape)))
    assert forward == pytest.approx(back, rel=1e-10)


def test_greville_steps_are_even_on_even_knots_and_smaller_where_knots_bunch() -> None:
    even = np.r_[[0.0] * 4, np.linspace(0, 1, 7)[1:-1], [1.0] * 4]
    assert np.ptp(greville_steps(even, len(even) - 4)[2:-2]) < 1e-9  # the clamped ends' are shorter
    bunched = np.r_[[0.0] * 4, [0.2, 0.45, 0.48, 0.5, 0.52, 0.55, 0.8], [1.0] * 4]
    steps = greville_steps(bunched, len(bunched) - 4)
    assert steps[len(steps) // 2] < 0.5 * steps.max()


def test_no_viseme_or_emotion_creases_the_cheeks(monkeypatch: pytest.MonkeyPatch) -> None:
    """The sharpest bend of the cheeks' normals in any pose (tools/crease.py, tessellation
    120): was 53 deg/mm (fear) with the targets smoothed over the control points' count;
    4 in the neutral face, under 8 in most poses now, 9.8 at most (disgust: its targets fitted
    smoother still, tools/fit_head.py SMOOTHER)."""
    monkeypatch.syspath_prepend(str(ROOT))
    from tools.crease import measure

    rows = measure(120)
    worst = max(rows, key=lambda r: r[1])
    assert worst[1] < 12.0, worst
    neutral = next(r for r in rows if r[0] == "neutral")
    assert sum(r[1] > 2 * neutral[1] for r in rows) <= 3, rows
