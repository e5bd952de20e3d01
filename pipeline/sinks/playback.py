"""Placed playback: audio waits at its own sample positions on one session timeline.

It is the framework's (not a plugin's) because the live sinks share it: the core
`null`/`wav` sinks as well as the `sounddevice` plugin; nothing here touches a device.

A live session has one media timeline that keeps running between utterances
(silence is played, so idle animation has a time to follow). Each chunk is
written at its `start_sample`; the device (or a wall-clock pacer standing in for
one) reads blocks from `cursor` on. The clock is re-anchored at every block to
the time that block's first sample reaches the speaker, so it cannot drift from
the audio, however long the session.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable

import numpy as np


def fade_ramp(first: int, stop: int, length: int) -> np.ndarray:
    """Gains for samples `first` to `stop` of a linear fade to silence `length` samples long."""
    return (1.0 - (np.arange(first, stop, dtype=np.float64) + 1) / max(1, length)).astype(np.float32)


class PlaybackBuffer:
    """Thread-safe samples placed on the session timeline, read block by block."""

    def __init__(self, sample_rate: int) -> None:
        self.sample_rate = sample_rate
        self._lock = threading.Lock()
        self._room = threading.Condition(self._lock)
        self._segments: deque[tuple[int, np.ndarray]] = deque()
        self.cursor = 0
        """Next sample to hand to the device: everything before it is gone."""
        self.end = 0
        """End of the audio written so far."""
        self._hold_from: int | None = None
        self.underruns = 0
        """Blocks that found no data while an utterance was still being written."""
        self.late_samples = 0
        """Samples written after the device had already passed their position (dropped)."""
        self.blocks = 0

    def next_free(self, guard: int = 0) -> int:
        """Where audio written now starts without a gap or a late head: after what is queued,
        and at least `guard` samples after the device's read position."""
        with self._lock:
            return max(self.end, self.cursor + guard)

    def ahead(self) -> int:
        """Samples queued but not yet handed to the device."""
        with self._lock:
            return max(0, self.end - self.cursor)

    def write(self, start: int, samples: np.ndarray) -> None:
        samples = np.asarray(samples, dtype=np.float32).reshape(-1)
        with self._lock:
            if start < self.end:  # overlaps what is queued: the newer write loses its head
                cut = self.end - start
                samples, start = samples[cut:], self.end
            if start < self.cursor:
                cut = min(len(samples), self.cursor - start)
                self.late_samples += cut
                samples, start = samples[cut:], start + cut
            if len(samples):
                self._segments.append((start, samples))
                self.end = start + len(samples)

    def hold(self, from_sample: int) -> None:
        """An utterance is being written from `from_sample` on: a block past the end of
        the data from there is an underrun, until `release`."""
        with self._lock:
            self._hold_from = from_sample

    def release(self) -> None:
        with self._lock:
            self._hold_from = None

    def read_into(self, out: np.ndarray) -> int:
        """Fill `out` (1-D float32) with the next block, silence where nothing is placed;
        return the block's first sample index."""
        frames = len(out)
        with self._lock:
            start = self.cursor
            stop = start + frames
            out.fill(0.0)
            segments = self._segments
            while segments:
                seg_start, data = segments[0]
                seg_end = seg_start + len(data)
                if seg_start >= stop:
                    break
                lo, hi = max(seg_start, start), min(seg_end, stop)
                if hi > lo:
                    out[lo - start : hi - start] = data[lo - seg_start : hi - seg_start]
                if seg_end <= stop:
                    segments.popleft()
                else:
                    break
            if self._hold_from is not None and stop > self._hold_from and stop > self.end:
                self.underruns += 1
            self.cursor = stop
            self.blocks += 1
            self._room.notify_all()
        return start

    def fade_out(self, fade_samples: int, ramp_start: int | None = None) -> int:
        """Ramp what is queued down to silence over `fade_samples` from `ramp_start` (the read
        position by default; a sink that rewrites what it already handed on fades that part
        itself and starts the ramp earlier), drop the rest; return where the sound ends."""
        with self._lock:
            self._hold_from = None
            origin = self.cursor if ramp_start is None else ramp_start
            start, stop = max(self.cursor, origin), origin + max(0, fade_samples)
            kept: deque[tuple[int, np.ndarray]] = deque()
            for seg_start, data in self._segments:
                seg_end = seg_start + len(data)
                lo, hi = max(seg_start, start), min(seg_end, stop)
                if hi <= lo:
                    continue
                part = data[lo - seg_start : hi - seg_start].copy()
                part *= fade_ramp(lo - origin, hi - origin, stop - origin)
                kept.append((lo, part))
            self._segments = kept
            faded_before = origin < self.cursor
            self.end = min(self.end, stop if kept or faded_before else start)
            self._room.notify_all()
            return self.end if faded_before else max(self.end, start)

    def wait_for_room(self, max_ahead: int, timeout: float) -> bool:
        """Block while more than `max_ahead` samples are queued (the bound on the buffer)."""
        deadline = time.monotonic() + timeout
        with self._lock:
            while self.end - self.cursor > max_ahead:
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._room.wait(min(left, 0.05))
            return True

    def wake(self) -> None:
        with self._lock:
            self._room.notify_all()


class DacClock:
    """Media time of the sample leaving the speaker now.

    Anchored at each block: sample `block_start` is heard at monotonic time `dac`
    (from the device's DAC time for that buffer). Between blocks it runs on the
    monotonic clock; it never goes back and never passes the audio already handed
    to the device, so a stalled device holds the face rather than running ahead.
    """

    def __init__(self, sample_rate: int, pump: Callable[[], None] | None = None) -> None:
        self.sample_rate = sample_rate
        self._pump = pump
        """Called before reading the time (a wall-clock pacer consumes its blocks there)."""
        self._anchor: tuple[int, float, int] | None = None  # block start, dac (monotonic), block end
        self._lock = threading.Lock()
        self._last = 0.0
        self.log: list[tuple[int, int, float]] | None = None
        """(block start, frames, DAC time in monotonic seconds) per block when logging."""

    def anchor(self, block_start: int, frames: int, dac_monotonic: float) -> None:
        self._anchor = (block_start, dac_monotonic, block_start + frames)
        if self.log is not None:
            self.log.append((block_start, frames, dac_monotonic))

    def reading(self, heard_sample: float, at_monotonic: float, handed_to: int) -> None:
        """Anchor on a reading of the device's own clock (sample `heard_sample` heard at
        `at_monotonic`), for devices that can say what is heard now; not logged."""
        self._anchor = (0, at_monotonic - heard_sample / self.sample_rate, handed_to)

    def media_at(self, monotonic: float) -> float:
        """Media time heard at monotonic time `monotonic` (near now), from the latest block."""
        anchor = self._anchor
        if anchor is None:
            return 0.0
        start, dac, end = anchor
        sample = start + (monotonic - dac) * self.sample_rate
        return min(max(sample, 0.0), float(end)) / self.sample_rate

    def now(self) -> float:
        if self._pump is not None:
            self._pump()
        value = self.media_at(time.monotonic())
        with self._lock:
            if value < self._last:
                return self._last
            self._last = value
            return value


class WallPacer:
    """Stands in for a sound card: consumes the buffer at the wall clock's pace, in blocks,
    whenever someone looks (no thread). Used by the null sink and the `auto` fallback."""

    def __init__(self, buffer: PlaybackBuffer, clock: DacClock, block: int = 256) -> None:
        self.buffer, self.clock, self.block = buffer, clock, block
        self._scratch = np.zeros(block, np.float32)
        self._origin: float | None = None
        self._lock = threading.Lock()

    def start(self) -> None:
        self._origin = time.monotonic()
        self.clock.anchor(0, 0, self._origin)

    def pump(self) -> None:
        if self._origin is None:
            return
        with self._lock:
            due = int((time.monotonic() - self._origin) * self.buffer.sample_rate) + self.block
            rate = self.buffer.sample_rate
            while self.buffer.cursor + self.block <= due:
                start = self.buffer.read_into(self._scratch)
                self.clock.anchor(start, self.block, self._origin + start / rate)
