"""The face's mouth opening trimmed without notches (tools/ict_model.py builds it).

The fit trims away the texels of the face chart that fold in the neutral pose
(plugins/nurbs/fitting.py's trim_folds), texel by texel, so the opening between the lips is
left with notches: tongues of kept surface a few texels wide reaching into it. A notch is
surface the targets were not fitted to hold (ICT has no skin there), and with the jaw open
and the lips funnelled it folds up as a fin: in `oh` a red shard stood in front of the lower
incisors. The opening is closed along its rows, which fills every notch narrower than the
closing's line and leaves the opening's ends (the mouth's corners) and the small trims
beside it as they were.
"""

from __future__ import annotations

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from tools.flood import flood

CLOSING_HALF = 15 / 1024
"""Half the closing's line, as a share of the texture's width: notches up to twice as wide are
filled (the fin's was 15 texels of 1024)."""


def close_rows(mask: np.ndarray, half: int) -> np.ndarray:
    """Morphological closing along each row with a line of 2 * half + 1 texels."""
    if half < 1:
        return mask.copy()
    width = 2 * half + 1
    dilated = sliding_window_view(np.pad(mask, ((0, 0), (half, half))), width, axis=1).any(-1)
    padded = np.pad(dilated, ((0, 0), (half, half)), constant_values=True)
    return sliding_window_view(padded, width, axis=1).all(-1)


def close_mouth_opening(kept: np.ndarray, points: np.ndarray, mouth: np.ndarray) -> np.ndarray:
    """`kept` (texels kept by the trim) with the mouth opening's notches trimmed too.

    `points`: (rows, columns, 3) the neutral surface at each texel (kept or not), in the
    texture's layout; `mouth`: a point between the lips. The opening is the trimmed region
    whose surface comes nearest to it."""
    trimmed = ~kept
    if not trimmed.any():
        return kept
    distance = np.linalg.norm(points - mouth, axis=-1)
    distance[kept] = np.inf
    seed = np.unravel_index(int(np.argmin(distance)), distance.shape)
    start = np.zeros_like(trimmed)
    start[seed] = True
    opening = flood(trimmed, start)
    half = round(CLOSING_HALF * kept.shape[1])
    return kept & ~close_rows(opening, half)
