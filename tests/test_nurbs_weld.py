"""The weld's edge weight: 1/2 on a trimming mask's edge, fading over `band` texels."""

from __future__ import annotations

import numpy as np

from mimika.plugins.nurbs.weld import edge_weight


def eroded_depth(kept: np.ndarray, band: int) -> np.ndarray:
    """Reference: erosions inside minus dilations outside, by 3 x 3 filters with edge padding."""
    depth = np.zeros(kept.shape)
    inside = outside = kept
    for _ in range(band):
        windows = [
            np.lib.stride_tricks.sliding_window_view(np.pad(m, 1, mode="edge"), (3, 3))
            for m in (inside, outside)
        ]
        inside, outside = windows[0].min(axis=(2, 3)), windows[1].max(axis=(2, 3))
        depth += inside.astype(float) - (outside == 0)
    return depth


def test_edge_weight_is_half_on_the_edge_and_matches_repeated_erosion() -> None:
    rng = np.random.default_rng(3)
    kept = np.zeros((64, 80), bool)
    kept[10:50, 12:70] = True
    kept[20:30, 30:40] = False  # a hole, as the eyes are
    kept |= rng.random(kept.shape) > 0.97  # specks, and the mask touches the border
    alpha = kept.astype(np.uint8) * 255
    h, w = kept.shape
    rows, cols = np.mgrid[0:h, 0:w]
    uv = np.stack([(cols.ravel() + 0.5) / w, 1.0 - (rows.ravel() + 0.5) / h], axis=1)
    for band in (1, 3, 6):
        want = np.clip(0.5 - 0.5 * eroded_depth(kept, band) / band, 0.0, 1.0).ravel()
        np.testing.assert_allclose(edge_weight(alpha, band, uv), want, atol=1e-6)
    weight = edge_weight(alpha, 4, uv).reshape(h, w)
    assert weight[30, 20] == 0.0 and weight[0, 0] == 1.0  # deep inside; far outside
    assert 0.0 < weight[10, 40] < 1.0  # on the edge
