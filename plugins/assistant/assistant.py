"""The Assistant API: a talking face you can say things to, from Python.

```python
from mimika.plugins.assistant import Assistant

with Assistant.from_profile("assistant-headless") as face:
    face.on("word", lambda e: print(e.text, round(e.time, 2)))
    first = face.say("[joy 60%] Hello! Nice to see you.")
    face.say("This sentence waits its turn.")
    first.wait()
    face.set_emotion("surprise", 0.8)
    face.interrupt()                      # stop now, drop what is queued
```
It is a thin layer over the live driver (pipeline/live/driver.py): the driver speaks, draws
and raises its callbacks when the audio clock reaches them; this turns them into one
event stream (callbacks or an iterator) of plain records (plugins/assistant/events.py)
with the media time and the clock at which each was raised, and adds lookups by
utterance id, set_emotion(), and building everything from a profile.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from mimika.pipeline.api import (
    ConfigError,
    Emotion,
    LiveDriver,
    MarkedText,
    Pipeline,
    Registry,
    StageError,
    TextError,
    Utterance,
    Word,
    build_pipeline,
    limit,
    load_registry,
    parse_marked_text,
)

from .events import (
    EVENT_NAMES,
    AssistantEvent,
    AssistantFailed,
    EmotionChanged,
    UtteranceFinished,
    UtteranceStarted,
    WordSpoken,
)
from .protocol import break_seconds

Listener = Callable[[AssistantEvent], None]
_CLOSED = object()


class Assistant:
    """Say, interrupt, set the emotion; hear of every start, word, emotion and finish."""

    def __init__(self, driver: LiveDriver, pipeline: Pipeline | None = None) -> None:
        self.driver = driver
        self.pipeline = pipeline
        self._lock = threading.Lock()
        self._listeners: list[Listener] = []
        self._live: dict[int, Utterance] = {}
        self._closed = False
        self._prepared = False
        driver.on("utterance_started", self._started)
        driver.on("word", self._word)
        driver.on("emotion", self._emotion)
        driver.on("utterance_finished", self._finished)
        driver.on("error", self._failed)

    @classmethod
    def from_profile(
        cls,
        profile: str = "assistant",
        overrides: Iterable[str] = (),
        registry: Registry | None = None,
    ) -> Assistant:
        """Build the five stages and the live driver from a profile (name or path); not started."""
        registry = registry or load_registry()
        pipeline = build_pipeline(profile, list(overrides), registry)
        try:
            driver = LiveDriver.from_pipeline(pipeline)
        except BaseException:
            pipeline.close()
            raise
        return cls(driver, pipeline)

    # --- running ---------------------------------------------------------------------

    def start(self) -> Assistant:
        """Start speaking and drawing in background threads (headless use, or any window
        renderer that may run off the main thread); returns self."""
        self._prepare()
        self.driver.start(background_loop=True)
        return self

    def open(self) -> Assistant:
        """Open the sink and start synthesis, ready to speak at once; run() then draws in the
        calling thread. Opening a sound card can take a second (PulseAudio settles), so a
        server opens first and listens after."""
        self._prepare()
        self.driver.start(background_loop=False)
        return self

    def _prepare(self) -> None:
        if not self._prepared:
            self._prepared = True
            self.warm_up()

    def warm_up(self) -> None:
        """Synthesize and map one short sentence off the record, so the first reply does not
        pay for loading voices and tables (that made its first words 40-60 ms late here)."""
        from mimika.pipeline.api import synthesize_all

        live = self.driver.mapper
        mapper = type(live)(live.config, live.context)
        try:
            chunks, events = synthesize_all(self.driver.synthesizer, parse_marked_text("[joy 50%] Hello."))
            end = max((c.end for c in chunks), default=1.0)
            mapper.map(events, end)
            if self.driver.animator is not None:
                self.driver.animator.bind(mapper.track)
                self.driver.animator.mesh_at(end / 2)
        finally:
            mapper.close()

    def run(self, until: Callable[[], bool] | None = None) -> None:
        """Run the render loop in this thread (a window wants the main thread) until
        `until()` is true, the window closes, or Ctrl-C; then close everything."""
        try:
            self.open()
            self.driver.run(until)
        finally:
            self.close()

    def close(self) -> None:
        """Stop the driver and the stages; iterators from events() end. Safe to call twice."""
        if self._closed:
            return
        self._closed = True
        try:
            self.driver.close()
        finally:
            if self.pipeline is not None:
                # the driver's mapper is the current one (interrupt() makes a fresh one)
                for stage in (self.pipeline.synthesizer, self.driver.mapper, self.pipeline.animator):
                    stage.close()
            with self._lock:
                listeners = list(self._listeners)
            for listener in listeners:
                if isinstance(listener, _Subscription):
                    listener.end()

    def __enter__(self) -> Assistant:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- speaking -----------------------------------------------------------------------

    def say(self, text: str | MarkedText) -> Utterance:
        """Queue marked text; returns its handle (id, done(), wait(), cancel()).

        The text is checked here, so a mistake is a ConfigError for this call and never
        reaches the driver's worker.
        """
        if isinstance(text, str):
            try:
                text = parse_marked_text(text)
            except TextError as exc:
                raise ConfigError(f"marked text, {exc}") from None
        if not text.text.strip():
            raise ConfigError("nothing to say: the text has no words")
        pauses, cap = break_seconds(text), limit("max_utterance_seconds")
        if pauses > cap:  # refused now rather than cut off after holding the face that long
            raise ConfigError(
                f"marked text: its breaks add up to {pauses:g} s; an utterance may last at most "
                f"{cap:g} s (MIMIKA_MAX_UTTERANCE_SECONDS)"
            )
        with self._lock:
            utterance = self.driver.say(text)
            if not utterance.done():
                self._live[utterance.id] = utterance
        if utterance.error is not None:
            raise StageError(f"cannot speak: {utterance.error}")
        return utterance

    def interrupt(self) -> None:
        """Stop what is being said now and drop everything queued (barge-in)."""
        self.driver.interrupt()

    def cancel(self, utterance_id: int) -> bool:
        """Cancel one utterance by id; False when it is unknown or already over."""
        with self._lock:
            utterance = self._live.get(utterance_id)
        if utterance is None or utterance.done():
            return False
        utterance.cancel()
        return True

    def set_emotion(self, name: str, intensity: float = 1.0) -> None:
        """Show `name` at `intensity` (0..1) from now on, until a marker or another call;
        an unknown name or an intensity outside 0..1 is a ConfigError (the driver checks).
        Its EmotionChanged event (id None) comes from the event thread, just after."""
        self.driver.set_emotion(name, intensity)  # announced by the driver's emotion callback

    def now(self) -> float:
        """Media time being heard now (seconds on the session timeline)."""
        return float(self.driver.sink.clock.now())

    def pending(self) -> int:
        """Utterances queued or being spoken."""
        with self._lock:
            return sum(1 for u in self._live.values() if not u.done())

    def idle(self) -> bool:
        return self.driver.idle()

    # --- events ---------------------------------------------------------------------------

    def add_listener(self, listener: Listener) -> Callable[[], None]:
        """Call `listener(event)` for every event (on the driver's event thread: keep it
        quick); returns a function that removes it."""
        with self._lock:
            self._listeners.append(listener)

        def remove() -> None:
            with self._lock:
                if listener in self._listeners:
                    self._listeners.remove(listener)

        return remove

    def on(self, kind: str, callback: Listener) -> Callable[[], None]:
        """`kind` is started, word, emotion, finished or error (the protocol's names)."""
        if kind not in EVENT_NAMES.values():
            raise ConfigError(f"unknown assistant event '{kind}' (known: {', '.join(EVENT_NAMES.values())})")
        return self.add_listener(lambda event: callback(event) if EVENT_NAMES[type(event)] == kind else None)

    def events(self, timeout: float | None = None) -> Iterator[AssistantEvent]:
        """Every event from now on, in order; ends when the assistant closes, or after
        `timeout` seconds with no event."""
        subscription = _Subscription()
        remove = self.add_listener(subscription)
        try:
            yield from subscription.drain(timeout)
        finally:
            remove()

    # --- from the driver's event thread --------------------------------------------------

    def _emit(self, event: AssistantEvent) -> None:
        with self._lock:
            listeners = list(self._listeners)
        for listener in listeners:
            listener(event)

    def _started(self, utterance: Utterance) -> None:
        now = self.now()
        first = utterance.first_write_at
        latency = first - utterance.said_at if first is not None else None
        start = utterance.start if utterance.start is not None else now
        text = utterance.text.text.strip()
        self._emit(UtteranceStarted(utterance.id, text, start, now, time.monotonic(), latency, first))

    def _word(self, utterance: Utterance, word: Word) -> None:
        fields = (word.text, word.start, word.end, word.char_start, word.char_end)
        self._emit(WordSpoken(utterance.id, *fields, self.now(), time.monotonic()))

    def _emotion(self, utterance: Utterance | None, emotion: Emotion) -> None:
        """A marker reached (its utterance's), or set_emotion() (None)."""
        owner = utterance.id if utterance is not None else None
        fields = (emotion.name, emotion.intensity, emotion.start)
        self._emit(EmotionChanged(owner, *fields, self.now(), time.monotonic()))

    def _finished(self, utterance: Utterance) -> None:
        """The driver raises this once per utterance, whatever became of it."""
        with self._lock:
            self._live.pop(utterance.id, None)
        done = utterance.state == "done"
        end = utterance.end if done and utterance.end is not None else self.now()
        error = None if done or utterance.error is None else str(utterance.error)
        self._emit(UtteranceFinished(utterance.id, utterance.state, end, self.now(), time.monotonic(), error))

    def _failed(self, utterance: Utterance | None, error: BaseException) -> None:
        """The driver's error callback: only a driver that stopped is AssistantFailed; one
        utterance the synthesizer refused is its `finished` event, state "failed"."""
        if utterance is None:
            self._emit(AssistantFailed(str(error), self.now(), time.monotonic()))


class _Subscription:
    """A listener that queues events for one events() iterator."""

    def __init__(self) -> None:
        self.queue: queue.Queue[Any] = queue.Queue()

    def __call__(self, event: AssistantEvent) -> None:
        self.queue.put(event)

    def end(self) -> None:
        self.queue.put(_CLOSED)

    def drain(self, timeout: float | None) -> Iterator[AssistantEvent]:
        while True:
            try:
                item = self.queue.get(timeout=timeout)
            except queue.Empty:
                return
            if item is _CLOSED:
                return
            yield item
