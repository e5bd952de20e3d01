"""Raise word, emotion, start and finish events when the audio clock reaches them.

The live driver raises its callbacks from the render loop, once per frame, so an
event is late by up to one frame time, and a frame of the nurbs head costs
1.5-90 ms here depending on tessellation and load: too coarse for captions that
must be within 30 ms of the sound. This timer keeps its own schedule instead: it
learns each word and emotion the moment the driver feeds it to the mapper (the
mapper's class is subclassed so that `feed` also tells the timer, which still
works when the driver rebuilds the mapper on interrupt), and a thread sleeps
until the sink's clock reaches the next one.
"""

from __future__ import annotations

import contextlib
import heapq
import itertools
import threading
from collections.abc import Callable, Iterator
from typing import Any

from pipeline.events import Emotion, Event, Word
from pipeline.live import LiveDriver, Utterance
from pipeline.stages import Mapper

MAX_SLEEP = 0.02
"""Seconds between clock checks when nothing is due (the clock may jump, e.g. after a pause)."""


def tap_mapper(mapper: Mapper, on_feed: Callable[[Event], None]) -> Mapper:
    """A mapper of a subclass of `mapper`'s class whose feed() also calls `on_feed`.

    The driver makes a fresh mapper with `type(mapper)(config, context)` on
    interrupt; being a class, the tap survives that.
    """
    base = type(mapper)

    def feed(self: Mapper, event: Event) -> None:
        on_feed(event)  # first: scheduling is cheap, the mapper's work may not be
        base.feed(self, event)

    tapped = type(base.__name__, (base,), {"feed": feed, "__module__": base.__module__, "untapped": base})
    mapper.close()
    return tapped(mapper.config, mapper.context)


_caller_feed = threading.local()


@contextlib.contextmanager
def caller_feed() -> Iterator[None]:
    """Events fed to the mapper inside this block are the caller's own (set_emotion), which the
    caller announces itself; the timer must not credit them to the utterance being spoken."""
    _caller_feed.active = True
    try:
        yield
    finally:
        _caller_feed.active = False


class EventTimer:
    """Calls `emit(kind, utterance, payload)` as the clock reaches each start, word, emotion, end."""

    def __init__(self, driver: LiveDriver, emit: Callable[[str, Utterance, Any], None]) -> None:
        self.driver = driver
        self.emit = emit
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._heap: list[tuple[float, int, str, Utterance, Any]] = []
        self._order = itertools.count()
        self._utterances: list[Utterance] = []
        """Said and not yet finished, oldest first."""
        self._announced: set[int] = set()
        self._over: set[int] = set()
        """Finished (by the driver or by this timer): their remaining events are dropped."""
        self._thread = threading.Thread(target=self._run, name="mimika-assistant-events", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._wake.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)

    def track(self, utterance: Utterance) -> None:
        with self._lock:
            self._utterances.append(utterance)
        self._wake.set()

    def forget(self, utterance: Utterance) -> None:
        with self._lock:
            self._over.add(utterance.id)
            if utterance in self._utterances:
                self._utterances.remove(utterance)

    def on_feed(self, event: Event) -> None:
        """From the driver's synthesis thread, inside mapper.feed(): schedule words and emotions."""
        if not isinstance(event, (Word, Emotion)) or getattr(_caller_feed, "active", False):
            return
        with self._lock:
            placed = [u for u in self._utterances if u.start_sample is not None and not u.done()]
            if not placed:
                return
            owner = max(placed, key=lambda u: u.start_sample or 0)  # the one being synthesized
            kind = "word" if isinstance(event, Word) else "emotion"
            heapq.heappush(self._heap, (event.start, next(self._order), kind, owner, event))
        self._wake.set()

    def _run(self) -> None:
        sink = self.driver.sink
        while not self._stop.is_set():
            now = sink.clock.now()  # looked up each time: the sink makes a new clock when it opens
            due = self._due(now)
            for kind, utterance, payload in due:
                self.emit(kind, utterance, payload)
            wait = self._next_in(now)
            self._wake.clear()
            if not due:
                self._wake.wait(min(MAX_SLEEP, max(wait, 0.0005)))

    def _due(self, now: float) -> list[tuple[str, Utterance, Any]]:
        """Everything the clock has reached, in media-time order; at one instant an end
        comes before the next start, and a start before its words."""
        due: list[tuple[float, int, int, str, Utterance, Any]] = []
        with self._lock:
            for utterance in self._utterances:
                start = utterance.start
                if utterance.id not in self._announced and start is not None and now >= start:
                    if utterance.state in ("cancelled", "failed"):
                        continue
                    self._announced.add(utterance.id)
                    due.append((start, 1, next(self._order), "started", utterance, None))
            while self._heap and self._heap[0][0] <= now:
                when, order, kind, utterance, event = heapq.heappop(self._heap)
                if utterance.id in self._announced and utterance.id not in self._over:
                    due.append((when, 2, order, kind, utterance, event))
            for utterance in list(self._utterances):
                end = utterance.end
                if utterance.id in self._announced and end is not None and now >= end:
                    if utterance.state not in ("cancelled", "failed"):
                        due.append((end, 0, next(self._order), "finished", utterance, None))
                    self._utterances.remove(utterance)
                    self._over.add(utterance.id)
        due.sort(key=lambda item: item[:3])
        return [(kind, utterance, payload) for _, _, _, kind, utterance, payload in due]

    def _next_in(self, now: float) -> float:
        with self._lock:
            times = [self._heap[0][0]] if self._heap else []
            for utterance in self._utterances:
                start, end = utterance.start, utterance.end
                if start is not None and utterance.id not in self._announced:
                    times.append(start)
                if end is not None:
                    times.append(end)
        return min(times) - now if times else MAX_SLEEP
