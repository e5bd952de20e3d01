"""tools/mouth_trim.py: the mouth opening's notches are trimmed, nothing else."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tools.mouth_trim import close_mouth_opening


def test_a_notch_into_the_mouth_opening_is_trimmed_and_the_rest_kept() -> None:
    kept = np.ones((60, 1024), bool)  # the face's texture is 1024 wide
    kept[20:40, 300:700] = False  # the opening
    kept[32:40, 500:515] = True  # a notch of kept surface reaching up into it from below
    kept[25:30, 270:290] = False  # a small trim beside it, 10 texels from the opening's end
    rows, cols = np.mgrid[:60, :1024]
    points = np.dstack([cols * 1e-4, -rows * 1e-4, np.zeros((60, 1024))])  # the texture's layout
    mouth = np.array([0.05, -0.003, 0.0])  # the opening's middle
    closed = close_mouth_opening(kept, points, mouth)
    assert not closed[32:40, 500:515].any()  # the notch is trimmed
    expected = kept.copy()
    expected[32:40, 500:515] = False
    assert np.array_equal(closed, expected)  # the opening's ends and the small trim as they were


def test_a_surface_with_no_opening_is_left_alone() -> None:
    kept = np.ones((8, 8), bool)
    assert np.array_equal(close_mouth_opening(kept, np.zeros((8, 8, 3)), np.zeros(3)), kept)
