"""The live driver's view of its sink: where an utterance starts, room to write, fades.

A live sink (pipeline/sinks/placed.py) answers these itself: `next_free_sample()`,
`wait_for_room()`, `hold()`/`release()`, `fade_out()`, `error`. A plain AudioSink
works too: utterances follow the audio written so far, the buffer is bounded by its
clock, and an interrupt cannot fade. This keeps that difference out of the driver.
"""

from __future__ import annotations

import math
import time

from ..errors import StageError
from ..events import AudioChunk
from ..stages import AudioSink


class LiveOutput:
    """One sink on the session timeline; the driver calls it under its own lock."""

    def __init__(self, sink: AudioSink, sample_rate: int) -> None:
        self.sink, self.sample_rate = sink, sample_rate
        self.written_end = 0
        """End (session sample) of the audio written and not faded away."""

    def open(self) -> None:
        """Open the sink at the session rate; any failure there is a one-line StageError."""
        try:
            self.sink.open(self.sample_rate)
        except StageError:
            raise
        except Exception as exc:
            raise StageError(f"audio sink could not open: {type(exc).__name__}: {exc}") from None

    def next_free(self) -> int:
        """The session sample where an utterance written now starts."""
        next_free = getattr(self.sink, "next_free_sample", None)
        if next_free is not None:
            return int(next_free())
        return max(self.written_end, math.ceil(self.sink.clock.now() * self.sample_rate))

    def hold(self, from_sample: int) -> None:
        """An utterance is being written from `from_sample`: gaps now count as underruns."""
        hold = getattr(self.sink, "hold", None)
        if hold is not None:
            hold(from_sample)

    def release(self) -> None:
        release = getattr(self.sink, "release", None)
        if release is not None:
            release()

    def write(self, chunk: AudioChunk) -> None:
        self.sink.write(chunk)
        self.written_end = max(self.written_end, chunk.end_sample)

    def fade_out(self, seconds: float) -> None:
        """Fade what is playing to silence over `seconds`, drop what is queued (no-op on a plain sink)."""
        fade_out = getattr(self.sink, "fade_out", None)
        if fade_out is not None:
            self.written_end = min(self.written_end, fade_out(seconds))

    def check(self) -> None:
        """Raise the sink's error, if its device failed."""
        error = getattr(self.sink, "error", None)
        if error is not None:
            raise error

    def wait_for_room(self, max_ahead: float, timeout: float) -> bool:
        """True once at most `max_ahead` seconds wait in the sink; False after about `timeout`."""
        self.check()
        wait = getattr(self.sink, "wait_for_room", None)
        if wait is not None:
            return bool(wait(max_ahead, timeout))
        if self.written_end / self.sample_rate - self.sink.clock.now() <= max_ahead:
            return True
        time.sleep(0.01)
        return False

    def wake(self) -> None:
        """Wake a synthesis thread blocked in wait_for_room (on close)."""
        wake = getattr(getattr(self.sink, "buffer", None), "wake", None)
        if wake is not None:
            wake()
