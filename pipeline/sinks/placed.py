"""The base class of live sinks: chunks placed on one session timeline, a clock that is the audio.

`PlacedSink` is what the live driver (pipeline/live/driver.py) needs from a sink beyond the
AudioSink contract: where the next utterance may start, a fade-out for interrupts,
a hold that turns missing data into counted underruns, an optional block log, and
observers told what was played and where a fade cut it (a listener's echo gate).
Subclasses place chunks and fade in `_place` and `_fade`; `write` and `fade_out` call
them and then tell the observers, so no subclass can forget to.
`PacedSink` consumes its buffer at the wall clock's pace: a sound card's stand-in
for machines without one (the core `null`/`wav` sinks are paced sinks). It lives in
the framework so that core sinks and device plugins build on it alike; no device here.
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

from ..errors import StageError
from ..events import AudioChunk
from ..stages import AudioSink, BuildContext, ConfigT
from .playback import DacClock, PlaybackBuffer, WallPacer

log = logging.getLogger(__name__)


class PlayedObserver(Protocol):
    """Told what a live sink is given to play, on the session timeline, and where a fade ends
    it: barge-in must tell Mimika's own voice in the microphone from the user's."""

    def played(self, chunk: AudioChunk) -> None: ...

    def faded(self, end_sample: int) -> None:
        """What was queued from `end_sample` on will not be heard."""


class PlacedSink(AudioSink[ConfigT]):
    """Common part of the live sinks; subclasses start and stop whatever consumes the buffer."""

    latency: float = 0.0
    """Seconds from handing a block to the device to hearing its first sample."""
    guard_samples: int = 0
    """Margin before a new utterance so the device never reads past its head mid-write."""

    def __init__(self, config: ConfigT | None = None, context: BuildContext | None = None) -> None:
        super().__init__(config, context)
        self.sample_rate = 0
        self.buffer: PlaybackBuffer | None = None
        self.clock: DacClock = DacClock(1)
        self.error: StageError | None = None
        """Set when the device failed; the driver stops on it."""
        self.device_underflows = 0
        """Blocks the host API flagged as output underflow."""
        self.samples_written = 0
        self.device_name = ""
        self._fallback: PlacedSink[Any] | None = None
        """The sink that plays instead, when this one's device could not be reached."""
        self._observers: list[PlayedObserver] = []

    def observe(self, observer: PlayedObserver) -> Callable[[], None]:
        """Tell `observer` of every write and fade from now on; returns what stops it."""
        self._observers.append(observer)
        return lambda: self._observers.remove(observer) if observer in self._observers else None

    # --- what a subclass provides -------------------------------------------------
    def _start(self) -> None:
        """Start consuming `self.buffer` and anchoring `self.clock`."""

    def _stop(self) -> None:
        """Stop consuming; safe to call twice."""

    def _fall_back(self, sink: PlacedSink[Any], why: str, instead: str) -> None:
        """Play through `sink` instead, saying why in one line: its buffer and clock become
        this one's, so the driver sees one sink whichever device plays."""
        log.warning("audio: %s; %s instead", why, instead)
        sink.open(self.sample_rate)
        self._fallback = sink
        self.buffer, self.clock = sink.buffer, sink.clock
        if getattr(self.config, "log", None):  # this sink's block log, whoever plays
            self.clock.log = []
        self.guard_samples = sink.guard_samples
        self.device_name = sink.device_name or f"{sink.name} (fallback)"

    # --- the AudioSink contract ------------------------------------------------------
    def open(self, sample_rate: int) -> None:
        if self.buffer is not None:
            self.close()
        self.sample_rate = int(sample_rate)
        self.buffer = PlaybackBuffer(self.sample_rate)
        self.clock = DacClock(self.sample_rate)
        if getattr(self.config, "log", None):
            self.clock.log = []
        self.error = None
        self.device_underflows = 0
        self._start()

    def write(self, chunk: AudioChunk) -> None:
        """Queue `chunk` at its start_sample on the session timeline (late parts are dropped
        and counted), and tell the observers."""
        self._place(chunk)
        for observer in self._observers:
            observer.played(chunk)

    def _place(self, chunk: AudioChunk) -> None:
        """What write() does for this sink; a subclass extends this, not write()."""
        if self._fallback is not None:
            self._fallback.write(chunk)
            self.samples_written = self._fallback.samples_written
            return
        if self.error is not None:
            raise self.error
        if self.buffer is None:
            raise StageError(f"audio '{self.name}': write() before open()")
        if chunk.sample_rate != self.sample_rate:
            raise StageError(
                f"audio '{self.name}': chunk at {chunk.sample_rate} Hz"
                f" on a sink opened at {self.sample_rate} Hz"
            )
        self.buffer.write(chunk.start_sample, chunk.samples)
        self.samples_written = max(self.samples_written, chunk.end_sample)

    def close(self) -> None:
        self._stop()
        if self._fallback is not None:
            self._fallback.close()
            self._fallback = None
        if self.buffer is not None:
            self.buffer.wake()
            self.write_block_log()
        self.buffer = None

    # --- what the live driver uses ---------------------------------------------------
    @property
    def name(self) -> str:
        return type(self).__name__

    def next_free_sample(self) -> int:
        """Where an utterance written now can start: right after what is queued, never
        under the device's read position."""
        if self._fallback is not None:
            return self._fallback.next_free_sample()
        if self.buffer is None:
            return 0
        return self.buffer.next_free(self.guard_samples)

    def hold(self, from_sample: int) -> None:
        if self.buffer is not None:
            self.buffer.hold(from_sample)

    def release(self) -> None:
        if self.buffer is not None:
            self.buffer.release()

    def fade_out(self, seconds: float) -> int:
        """Fade what is playing to silence over `seconds` and drop what is queued after;
        returns the sample where the sound ends (heard `latency` later)."""
        end = self._fade(seconds)
        for observer in self._observers:
            observer.faded(end)
        return end

    def _fade(self, seconds: float) -> int:
        """What fade_out() does for this sink; a subclass extends this, not fade_out()."""
        if self._fallback is not None:
            return self._fallback.fade_out(seconds)
        if self.buffer is None:
            return 0
        return self.buffer.fade_out(math.ceil(seconds * self.sample_rate))

    def wait_for_room(self, max_ahead_seconds: float, timeout: float) -> bool:
        if self._fallback is not None:
            return self._fallback.wait_for_room(max_ahead_seconds, timeout)
        if self.buffer is None:
            return True
        return self.buffer.wait_for_room(int(max_ahead_seconds * self.sample_rate), timeout)

    @property
    def underruns(self) -> int:
        """Host-flagged underflows plus blocks that found no data mid-utterance."""
        return self.device_underflows + (self.buffer.underruns if self.buffer is not None else 0)

    @property
    def late_samples(self) -> int:
        return self.buffer.late_samples if self.buffer is not None else 0

    def write_block_log(self) -> None:
        """JSON lines, one per block: {"sample", "frames", "dac"} (dac in monotonic seconds)."""
        path = getattr(self.config, "log", None)
        if not path or self.clock.log is None:
            return
        target = self.context.resolve(path)
        with Path(target).open("w", encoding="utf-8") as out:
            out.write(json.dumps({"kind": "blocks", "sample_rate": self.sample_rate}) + "\n")
            for sample, frames, dac in self.clock.log:
                out.write(json.dumps({"sample": sample, "frames": frames, "dac": dac}) + "\n")
        self.clock.log = []


class PacedSink(PlacedSink[ConfigT]):
    """Plays nothing, consumes its buffer at the wall clock's pace from open()."""

    block_samples = 256

    def __init__(self, config: ConfigT | None = None, context: BuildContext | None = None) -> None:
        super().__init__(config, context)
        self._pacer: WallPacer | None = None

    def _start(self) -> None:
        assert self.buffer is not None
        self._pacer = WallPacer(self.buffer, self.clock, self.block_samples)
        self.clock._pump = self._pacer.pump
        self.guard_samples = self.block_samples
        self._pacer.start()

    def _stop(self) -> None:
        self._pacer = None
        self.clock._pump = None

    def _place(self, chunk: AudioChunk) -> None:
        if self._pacer is not None:
            self._pacer.pump()
        super()._place(chunk)

    def next_free_sample(self) -> int:
        if self._pacer is not None:
            self._pacer.pump()
        return super().next_free_sample()

    def _fade(self, seconds: float) -> int:
        if self._pacer is not None:  # bring the cursor to now, or the fade lands in the past
            self._pacer.pump()
        return super()._fade(seconds)

    def wait_for_room(self, max_ahead_seconds: float, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        limit = int(max_ahead_seconds * self.sample_rate)
        while self.buffer is not None and self._pacer is not None:
            self._pacer.pump()
            if self.buffer.ahead() <= limit:
                return True
            if time.monotonic() >= deadline:
                return False
            time.sleep(min(0.01, max(0.0, deadline - time.monotonic())))
        return True
