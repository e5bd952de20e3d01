"""Clocks of media time: which sample of the audio is being heard now.

The audio sink owns the real clock; renderers only ask it. Times are counted in
samples where a sample rate is known (as aiortc counts media time), so that a
long session never accumulates float rounding.
"""

from __future__ import annotations

import threading
import time
from typing import Protocol, runtime_checkable


@runtime_checkable
class Clock(Protocol):
    def now(self) -> float:
        """Media time, in seconds, of what is heard at this instant."""


class ManualClock:
    """A clock moved by hand: for tests and tools that step media time themselves."""

    def __init__(self, start: float = 0.0) -> None:
        self._time = start

    def now(self) -> float:
        return self._time

    def set(self, seconds: float) -> None:
        self._time = seconds

    def advance(self, seconds: float) -> None:
        self._time += seconds


class WallClock:
    """Media time paced by the monotonic wall clock, for sinks with no device."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._origin: float | None = None
        self._paused_at: float | None = 0.0

    def start(self, at_media_time: float = 0.0) -> None:
        with self._lock:
            self._origin = time.monotonic() - at_media_time
            self._paused_at = None

    def pause(self) -> None:
        with self._lock:
            self._paused_at = self._now_locked()

    def now(self) -> float:
        with self._lock:
            return self._now_locked()

    def _now_locked(self) -> float:
        if self._paused_at is not None or self._origin is None:
            return self._paused_at or 0.0
        return time.monotonic() - self._origin
