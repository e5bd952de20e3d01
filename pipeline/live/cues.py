"""The live driver's cues: utterance starts and ends, words and emotions, raised when heard.

A thread of its own, keyed to the audio clock rather than to frames, so a slow frame
never makes a caption late: it sleeps until the next cue is due, and is woken when
something sooner may have become known (a cue fed, an utterance placed or ended).
"""

from __future__ import annotations

import heapq
import itertools
import math
import threading
from collections.abc import Callable, Iterator
from typing import Any

from .callbacks import Callbacks
from .utterance import Utterance, UtteranceState

MAX_SLEEP = 0.02
"""Seconds between clock checks when nothing is due (the clock may jump, e.g. after a stall)."""


class Cues:
    """Events (with the utterance they belong to) waiting for their media time to be heard."""

    def __init__(self) -> None:
        self._heap: list[tuple[float, int, str, Any, Any]] = []
        self._order = itertools.count()

    def add(self, time: float, kind: str, utterance: Any, event: Any) -> None:
        heapq.heappush(self._heap, (time, next(self._order), kind, utterance, event))

    def due(self, now: float) -> Iterator[tuple[float, str, Any, Any]]:
        """(time, kind, utterance, event) of every cue at or before `now`, in time order; taken off."""
        while self._heap and self._heap[0][0] <= now:
            time, _, kind, utterance, event = heapq.heappop(self._heap)
            yield time, kind, utterance, event

    def next_time(self) -> float | None:
        return self._heap[0][0] if self._heap else None

    def clear(self) -> None:
        self._heap.clear()


class CueDispatcher:
    """Raises the driver's timed callbacks. Shares the driver's lock and its list of
    utterances playing; `end(utterance, state)` is the driver's bookkeeping for a finish."""

    def __init__(
        self,
        lock: threading.RLock,
        playing: list[Utterance],
        callbacks: Callbacks,
        end: Callable[[Utterance, UtteranceState], None],
    ) -> None:
        self._lock, self._playing, self._callbacks, self._end = lock, playing, callbacks, end
        self.cues = Cues()
        self._wake = threading.Event()

    def add(self, time: float, kind: str, utterance: Utterance, event: Any) -> None:
        with self._lock:
            self.cues.add(time, kind, utterance, event)
        self._wake.set()

    def clear(self) -> None:
        """Drop every cue waiting (an interrupt); the caller holds the driver's lock."""
        self.cues.clear()

    def wake(self) -> None:
        """Something may be due sooner than the thread thinks (or it should stop)."""
        self._wake.set()

    def run(self, now: Callable[[], float], stop: threading.Event) -> None:
        """The thread's body, until `stop`; `now()` reads the audio clock."""
        while not stop.is_set():
            self._wake.clear()
            wait = self.tick(now())
            self._wake.wait(min(MAX_SLEEP, max(wait, 0.0005)))

    def tick(self, now: float) -> float:
        """Raise what the audio has reached, in media-time order; at one instant, utterance
        by utterance (an end before the next one's start), each start, words, end (so even
        an utterance of no length, a lone marker, starts before it ends). Returns seconds
        to the next."""
        due: list[tuple[float, int, int, str, Utterance, Any]] = []
        with self._lock:
            for utterance in self._playing:
                start, end = utterance.start, utterance.end
                if not utterance.started and start is not None and now >= start:
                    utterance.mark_started()
                    due.append((start, utterance.id, 0, "utterance_started", utterance, None))
                if end is not None and now >= end and utterance.started:
                    due.append((end, utterance.id, 2, "done", utterance, None))
            for time, kind, utterance, event in self.cues.due(now):
                due.append((time, utterance.id, 1, kind, utterance, event))
            due.sort(key=lambda item: item[:3])
            for _, _, _, kind, utterance, event in due:
                if kind == "done":
                    self._end(utterance, "done")
                elif kind == "utterance_started":
                    self._callbacks.emit(kind, utterance)
                elif not utterance.done():
                    self._callbacks.emit(kind, utterance, event)
            return self._next_time() - now

    def _next_time(self) -> float:
        """Media time of the next start, end or cue (the lock held)."""
        times = [t for t in (self.cues.next_time(),) if t is not None]
        for utterance in self._playing:
            start, end = utterance.start, utterance.end
            if not utterance.started and start is not None:
                times.append(start)
            elif end is not None:
                times.append(end)
        return min(times, default=math.inf)
