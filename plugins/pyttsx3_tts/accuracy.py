"""How far estimated phoneme boundaries lie from exact ones (espeak's own events) on the same text.

Phoneme sequences from text-to-phonemes and from synthesis differ a little
(stress marks, a reduced vowel), so they are matched first, by symbol with stress
marks removed; the error is the distance between matched phonemes' starts.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

import numpy as np

from mimika.pipeline.api import Phoneme

from .align import is_pause


def _key(symbol: str) -> str:
    return symbol.lstrip("'ˈˌ,%=")


def boundary_errors(estimated: Iterable[Phoneme], exact: Iterable[Phoneme]) -> np.ndarray:
    """Absolute start-time differences, in seconds, of the phonemes both sequences share."""
    est = [p for p in estimated if not is_pause(p.symbol)]
    ref = [p for p in exact if not is_pause(p.symbol)]
    matcher = difflib.SequenceMatcher(
        a=[_key(p.symbol) for p in est], b=[_key(p.symbol) for p in ref], autojunk=False
    )
    errors = [
        abs(est[block.a + k].start - ref[block.b + k].start)
        for block in matcher.get_matching_blocks()
        for k in range(block.size)
    ]
    return np.asarray(errors, dtype=np.float64)
