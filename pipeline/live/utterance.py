"""The handle LiveDriver.say() returns: what became of one line of text.

Apart from the driver so that code holding handles (the assistant, the cue thread) need
not know the driver: it gets a `cancel` callable instead. The driver sets the timing
fields under its own lock; the handle owns its state changes (`mark_started`, `finish`).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Literal

from ..text import MarkedText

UtteranceState = Literal["queued", "speaking", "done", "cancelled", "failed"]


class Utterance:
    """The handle say() returns: what happened to one line of text."""

    def __init__(self, uid: int, text: MarkedText, cancel: Callable[[Utterance], None]) -> None:
        self.id = uid
        self.text = text
        self.state: UtteranceState = "queued"
        """queued -> speaking -> done, or cancelled / failed."""
        self.error: BaseException | None = None
        self.start_sample: int | None = None
        self.end_sample: int | None = None
        self.sample_rate = 0
        self.said_at = time.monotonic()
        self.first_write_at: float | None = None
        """Monotonic time its first sample reached the sink."""
        self.generation = 0
        """The driver's interrupt count when it was queued: an interrupt since cancels it, even
        one that came while the speech thread was taking it off the queue."""
        self._cancel = cancel
        self._done = threading.Event()
        self._started = False

    @property
    def start(self) -> float | None:
        return None if self.start_sample is None else self.start_sample / self.sample_rate

    @property
    def end(self) -> float | None:
        return None if self.end_sample is None else self.end_sample / self.sample_rate

    def done(self) -> bool:
        return self._done.is_set()

    def wait(self, timeout: float | None = None) -> bool:
        """True once heard to the end (or cancelled); raises the driver's error if it failed."""
        finished = self._done.wait(timeout)
        if finished and self.error is not None:
            raise self.error
        return finished

    def cancel(self) -> None:
        self._cancel(self)

    @property
    def started(self) -> bool:
        """Its first sample has been heard (and `utterance_started` raised)."""
        return self._started

    def mark_started(self) -> None:
        self._started = True
        self.state = "speaking"

    def finish(self, state: UtteranceState, error: BaseException | None = None) -> None:
        """The end, once: later calls change nothing (the caller holds the driver's lock)."""
        if self._done.is_set():
            return
        self.state, self.error = state, error
        self._done.set()

    def __repr__(self) -> str:
        return f"<Utterance {self.id} {self.state} {self.text.text[:30]!r}>"
