"""What every source hands the listener: 16 kHz mono int16 blocks with capture times."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

RATE = 16000
FRAME = 160
"""Samples in one 10 ms frame, the listener's unit."""


@dataclass(frozen=True)
class Block:
    samples: np.ndarray
    """int16, mono, at RATE."""
    captured: float
    """Monotonic time its first sample reached the microphone."""


class Source(ABC):
    """Blocks of captured audio, read by the listener's thread."""

    name = "source"

    @abstractmethod
    def read(self) -> Block | None:
        """The next block (waits for it); None at the end of the input."""

    @abstractmethod
    def close(self) -> None:
        """Stop capturing; safe to call twice, from another thread than read()'s."""
