"""What a listener hears: 16 kHz mono int16 blocks with capture times, from a source.

The listener plugin reads its own sources (a microphone, a WAV); another plugin may hand
it one (the assistant's server: a web page's microphone), so the contract lives here.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

CAPTURE_RATE = 16000


@dataclass(frozen=True)
class CaptureBlock:
    samples: np.ndarray
    """int16, mono, at CAPTURE_RATE."""
    captured: float
    """Monotonic time its first sample reached the microphone."""


class CaptureSource(ABC):
    """Blocks of captured audio, read by the listener's thread."""

    name = "source"

    @abstractmethod
    def read(self) -> CaptureBlock | None:
        """The next block (waits for it); None at the end of the input."""

    @abstractmethod
    def close(self) -> None:
        """Stop capturing; safe to call twice, from another thread than read()'s."""
