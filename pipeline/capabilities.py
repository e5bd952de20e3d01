"""What one plugin offers others beyond the stages, asked for through the registry.

A plugin registers a capability under its kind (`mimika_phonemizers`, `mimika_aligners`)
and another asks `context.capability("phonemizer", "espeak")` for it, so neither imports the
other and a third-party plugin can offer the same. These protocols are the contract.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    import numpy as np

    from .events import Event
    from .text import MarkedText


class Phonemizer(Protocol):
    """Text to phonemes, as a synthesizer of that voice would say them."""

    def has_voice(self, voice: str) -> bool:
        """Whether `voice` names one of its voices."""
        ...

    def phonemes(self, text: str, voice: str, ipa: bool = False) -> list[str]:
        """One string per clause: its words separated by spaces, a word's phonemes by '|'.
        ConfigError for an unknown voice."""
        ...


class Aligned(Protocol):
    events: tuple[Event, ...]
    """Phonemes tiling the audio, and words with their character spans."""
    confidence: float
    method: str


class Aligner(Protocol):
    """Phoneme and word times of a recording of known text."""

    def __call__(self, samples: np.ndarray, rate: int, text: MarkedText, voice: str) -> Aligned: ...
