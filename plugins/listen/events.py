"""What a listener tells the assistant, as plain frozen records.

`mono` is the process's monotonic time; times of speech are the capture times of its
samples (when they reached the microphone, as the audio stack reports it), so a
consumer can measure from the end of the user's speech to anything after it.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SpeechStarted:
    """The endpointer found the start of an utterance."""

    start: float
    """Capture time (monotonic) of its first sample."""
    mono: float
    kind: str = "speech"


@dataclass(frozen=True)
class Partial:
    """The recognizer's best guess so far of the utterance being spoken."""

    text: str
    mono: float
    kind: str = "partial"


@dataclass(frozen=True)
class Final:
    """The utterance ended; its transcript."""

    text: str
    start: float
    end: float
    """Capture times (monotonic) of the utterance's first and last speech samples."""
    mono: float
    kind: str = "final"


@dataclass(frozen=True)
class BargeIn:
    """The user started speaking over Mimika's voice (louder than its echo can be)."""

    onset: float
    """Capture time (monotonic) of the first frame of the user's speech."""
    mono: float
    kind: str = "barge_in"


@dataclass(frozen=True)
class Ended:
    """The source ran out (a WAV file's end) or failed (`error` says why, in one line)."""

    mono: float
    error: str | None = None
    kind: str = "ended"


ListenEvent = SpeechStarted | Partial | Final | BargeIn | Ended
