"""The handle LiveDriver.say() returns: what became of one line of text.

Apart from the driver so that code holding handles (the assistant, the cue thread) need
not know the driver; the driver alone sets its fields, under its own lock.
"""

from __future__ import annotations

import threading
import time
from typing import TYPE_CHECKING

from .text import MarkedText

if TYPE_CHECKING:
    from .live import LiveDriver


class Utterance:
    """The handle say() returns: what happened to one line of text."""

    def __init__(self, uid: int, text: MarkedText, driver: LiveDriver) -> None:
        self.id = uid
        self.text = text
        self.state = "queued"
        """queued -> speaking -> done, or cancelled / failed."""
        self.error: BaseException | None = None
        self.start_sample: int | None = None
        self.end_sample: int | None = None
        self.sample_rate = 0
        self.said_at = time.monotonic()
        self.first_write_at: float | None = None
        """Monotonic time its first sample reached the sink."""
        self._driver = driver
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
        self._driver.cancel(self)

    def __repr__(self) -> str:
        return f"<Utterance {self.id} {self.state} {self.text.text[:30]!r}>"
