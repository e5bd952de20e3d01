"""The connected part of a mask round some seeds: numpy only (tools/av_sync.py's mouth box,
tools/mouth_trim.py's mouth opening)."""

from __future__ import annotations

import numpy as np


def flood(mask: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """The texels of `mask` 4-connected to `seeds` (a boolean array like it) within it."""
    part = seeds & mask
    while True:
        grown = part.copy()
        grown[1:] |= part[:-1]
        grown[:-1] |= part[1:]
        grown[:, 1:] |= part[:, :-1]
        grown[:, :-1] |= part[:, 1:]
        grown &= mask
        if np.array_equal(grown, part):
            return part
        part = grown
