"""The live driver: speak utterances as they come, draw the face at the time being heard.

Synthesis runs in a worker thread and streams into the sink's bounded buffer; the
sink is the clock. Each utterance is placed on one session timeline at the sample
where its audio starts in the sink, and its events are shifted there before the
mapper sees them, so the mapper, the track and the animator only ever know media
time. The render loop draws `animator.mesh_at(clock.now() + compensation)`, where
compensation is the measured time from reading the clock to the buffer swap.

Live sinks (pipeline/live_sink.py: the core `null`/`wav` sinks, the `sounddevice` plugin)
offer `next_free_sample()`, `wait_for_room()`, `hold()`/`release()`, `fade_out()`
and `underruns`; a plain AudioSink works too, paced by its clock, without fades.
"""

from __future__ import annotations

import dataclasses
import heapq
import itertools
import json
import logging
import math
import queue
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .emotions import canonical_emotion, known_emotion_names
from .errors import ConfigError, StageError
from .events import AudioChunk, Emotion, Event, Word
from .scene import Scene
from .stages import Animator, AudioSink, Mapper, Renderer, Synthesizer
from .text import MarkedText, parse_marked_text
from .track import FaceTrack

log = logging.getLogger(__name__)

CALLBACKS = ("utterance_started", "utterance_finished", "word", "emotion", "error")


class LiveConfig(BaseModel):
    """The profile's `live:` section."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    fps: float | None = Field(None, gt=0)
    """Frames per second of the render loop; None takes the renderer's fps (else 60)."""
    compensation: float | None = None
    """Seconds added to the clock for the pose drawn; None measures render latency each frame."""
    display_latency: float = 0.0
    """Added to the measured compensation: scan-out time after the swap, if known."""
    horizon: float = Field(0.25, ge=0)
    """mapper.advance(now + horizon): how far ahead idle keys are written."""
    history: float = Field(2.0, gt=0)
    """Track keys older than this (seconds before now) are forgotten."""
    buffer_ahead: float = Field(1.0, gt=0)
    """At most this much audio waits in the sink; synthesis pauses beyond it."""
    fade: float = Field(0.02, ge=0, le=0.03)
    """interrupt(): the audio fades out over this long."""
    ease: float = Field(0.15, ge=0)
    """interrupt(): the face eases back to neutral over this long."""
    frame_log: str | None = None
    """JSON lines, one per frame: media time drawn, swap time, media time heard at the swap."""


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


class _EaseTrack(FaceTrack):
    """After an interrupt: the old track's pose eases into the new (neutral) track."""

    def __init__(self, old: FaceTrack, new: FaceTrack, start: float, ease: float) -> None:
        super().__init__(old.channels)
        self.old, self.new, self.t0, self.ease = old, new, start, max(ease, 1e-6)
        self._a = np.empty(len(old.channels))
        self._b = np.empty(len(old.channels))

    def weight(self, time: float) -> float:
        x = min(1.0, max(0.0, (time - self.t0) / self.ease))
        return x * x * (3 - 2 * x)

    def sample(self, time: float, out: np.ndarray | None = None) -> np.ndarray:
        w = self.weight(time)
        a = self.old.sample(time, self._a)
        b = self.new.sample(time, self._b)
        result = a + (b - a) * w
        if out is None:
            return result
        out[:] = result
        return out

    def value(self, channel: str, time: float) -> float:
        a, b = self.old.value(channel, time), self.new.value(channel, time)
        return a + (b - a) * self.weight(time)


def _shift(event: Event, seconds: float) -> Event:
    names = {f.name for f in dataclasses.fields(event)}
    changes = {k: getattr(event, k) + seconds for k in ("start", "end") if k in names}
    return dataclasses.replace(event, **changes)


class LiveDriver:
    """Runs the five built stages live. Thread-safe: say(), interrupt() and cancel() from any
    thread; callbacks run on one dispatcher thread, in order."""

    def __init__(
        self,
        synthesizer: Synthesizer,
        mapper: Mapper,
        animator: Animator | None,
        renderer: Renderer | None,
        sink: AudioSink,
        config: LiveConfig | None = None,
    ) -> None:
        self.synthesizer, self.mapper, self.animator = synthesizer, mapper, animator
        self.renderer, self.sink = renderer, sink
        self.config = config or LiveConfig()
        self.sample_rate = int(synthesizer.sample_rate)
        self.compensation = self.config.compensation if self.config.compensation is not None else 0.0
        self.error: StageError | None = None
        self.frames = 0
        self.frame_log: list[tuple[float, float, float]] = []
        """(media time drawn, swap time, media time heard at the swap) per frame."""
        self.record_frames = bool(self.config.frame_log)
        self.interrupted_by_user = False
        """run() ended on Ctrl-C (everything is closed by then)."""
        self._callbacks: dict[str, list[Callable[..., Any]]] = {name: [] for name in CALLBACKS}
        self._lock = threading.RLock()
        self._mapper_lock = threading.Lock()
        self._stop = threading.Event()
        self._queue: queue.Queue[Utterance] = queue.Queue()
        self._events: queue.Queue[tuple[str, tuple[Any, ...]] | None] = queue.Queue()
        self._timed: list[tuple[float, int, str, Utterance, Event]] = []
        self._order = itertools.count()
        self._ids = itertools.count(1)
        self._playing: list[Utterance] = []
        self._gen = 0
        self._written_end = 0
        self._ease: _EaseTrack | None = None
        self._threads: list[threading.Thread] = []
        self._loop_thread: threading.Thread | None = None
        self._opened = False
        self._closed = False

    # --- public API ----------------------------------------------------------------------
    def on(self, name: str, callback: Callable[..., Any]) -> Callable[..., Any]:
        """Register `callback` for one of CALLBACKS: utterance_started(u), utterance_finished(u),
        word(u, Word), emotion(u or None, Emotion), error(StageError). Returns it (a decorator too)."""
        if name not in self._callbacks:
            raise ValueError(f"unknown live event '{name}' (known: {', '.join(CALLBACKS)})")
        self._callbacks[name].append(callback)
        return callback

    def say(self, text: str | MarkedText) -> Utterance:
        """Queue `text` (marked text) to be spoken after what is queued; returns its handle."""
        marked = text if isinstance(text, MarkedText) else parse_marked_text(text)
        utterance = Utterance(next(self._ids), marked, self)
        utterance.sample_rate = self.sample_rate
        if self.error is not None or self._closed:
            self._end(utterance, "failed", self.error or StageError("the live driver is closed"))
            return utterance
        self._queue.put(utterance)
        return utterance

    def interrupt(self) -> None:
        """Stop speaking now: the audio fades out within `fade`, the face eases to neutral,
        and everything queued is cancelled."""
        with self._lock:
            self._gen += 1
            self._drain_queue()
            fade_out = getattr(self.sink, "fade_out", None)
            if fade_out is not None and self._opened:
                end = fade_out(self.config.fade)
                self._written_end = min(self._written_end, end)
            for utterance in list(self._playing):
                self._end(utterance, "cancelled")
            self._timed.clear()
            now = self.sink.clock.now()
            with self._mapper_lock:
                old = self._ease if self._ease is not None else self.mapper.track
                self.mapper = type(self.mapper)(self.mapper.config, self.mapper.context)
                self._ease = _EaseTrack(old, self.mapper.track, now + self.compensation, self.config.ease)
                if self.animator is not None:
                    self.animator.bind(self._ease)

    def set_emotion(self, name: str, intensity: float = 1.0) -> Emotion:
        """Show emotion `name` from the pose drawn next on, until a marker or another call."""
        canonical = canonical_emotion(name)
        if canonical is None:
            raise ConfigError(f"unknown emotion '{name}' (known: {', '.join(known_emotion_names())})")
        if not 0.0 <= intensity <= 1.0:
            raise ConfigError(f"emotion intensity {intensity} is outside 0..1")
        emotion = Emotion(self.sink.clock.now() + self.compensation, canonical, float(intensity))
        with self._mapper_lock:
            self.mapper.feed(emotion)
        self._emit("emotion", None, emotion)
        return emotion

    def cancel(self, utterance: Utterance) -> None:
        """Drop a queued utterance, or interrupt it if it is being spoken."""
        with self._lock:
            if utterance.done():
                return
            if utterance in self._playing:
                self.interrupt()
            else:
                utterance.state = "cancelled"  # the worker skips it
                self._end(utterance, "cancelled")

    def idle(self) -> bool:
        with self._lock:
            return not self._playing and self._queue.empty()

    def start(self, background_loop: bool = True) -> LiveDriver:
        """Open the sink and start the worker; with `background_loop` the render loop runs in
        its own thread too (headless use), otherwise call run() from the thread that owns
        the window."""
        if self._opened:
            return self
        try:
            self.sink.open(self.sample_rate)
        except StageError:
            raise
        except Exception as exc:
            raise StageError(f"audio sink could not open: {type(exc).__name__}: {exc}") from None
        self._opened = True
        if self.animator is not None:
            self.animator.bind(self.mapper.track)
        self._spawn(self._work, "mimika-synth")
        self._spawn(self._dispatch, "mimika-events")
        if background_loop:
            ready = threading.Event()
            self._loop_thread = self._spawn(lambda: self._render_loop(ready), "mimika-render")
            ready.wait()
            if self.error is not None:
                error = self.error
                self.close()
                raise error
        return self

    def run(self, until: Callable[[], bool] | None = None) -> None:
        """The render loop in this thread, until stop(), `until()`, the window closes, Ctrl-C,
        or an error (raised as StageError after everything is closed)."""
        self.start(background_loop=False)
        try:
            self._render_loop(None, until)
        except KeyboardInterrupt:
            self.interrupted_by_user = True
        finally:
            self.close()
        if self.error is not None:
            raise self.error

    def stop(self) -> None:
        self._stop.set()

    def close(self) -> None:
        """Stop every thread, close the sink and the renderer; safe to call twice."""
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        buffer_wake = getattr(getattr(self.sink, "buffer", None), "wake", None)
        if buffer_wake is not None:
            buffer_wake()
        current = threading.current_thread()
        dispatcher = None
        for thread in self._threads:
            if thread.name == "mimika-events":
                dispatcher = thread
            elif thread is not current:
                thread.join(timeout=5.0)
        self._drain_queue()
        for utterance in list(self._playing):
            self._end(utterance, "cancelled" if self.error is None else "failed", self.error)
        if self._opened:
            self.sink.close()
        self._events.put(None)
        if dispatcher is not None and dispatcher is not current:
            dispatcher.join(timeout=5.0)
        self._write_frame_log()

    def __enter__(self) -> LiveDriver:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def underruns(self) -> int:
        return int(getattr(self.sink, "underruns", 0))

    # --- synthesis worker ----------------------------------------------------------------
    def _work(self) -> None:
        while not self._stop.is_set():
            try:
                utterance = self._queue.get(timeout=0.05)
            except queue.Empty:
                continue
            if utterance.state != "queued":
                continue
            try:
                self._speak(utterance)
            except StageError as exc:
                self._fail(exc)
            except Exception as exc:
                name = type(self.synthesizer).__name__
                why = f"{type(exc).__name__}: {exc}"
                self._fail(StageError(f"synthesizer {name} failed mid-utterance: {why}"))

    def _speak(self, utterance: Utterance) -> None:
        gen = self._gen
        offset: int | None = None
        pending: list[Event] = []
        end = 0
        with self._lock:
            self._playing.append(utterance)
        stream = self.synthesizer.synthesize(utterance.text)
        try:
            for item in stream:
                if gen != self._gen or self._stop.is_set():
                    return
                if isinstance(item, AudioChunk):
                    if item.sample_rate != self.sample_rate:
                        message = f"synthesizer gave {item.sample_rate} Hz audio, not {self.sample_rate} Hz"
                        raise StageError(message)
                    if offset is None:
                        offset = self._place(utterance)
                        for event in pending:
                            self._feed(event, offset, utterance, gen)
                    if not self._wait_for_room(gen):
                        return
                    with self._lock:
                        if gen != self._gen:
                            return
                        placed = AudioChunk(item.samples, item.start_sample + offset, item.sample_rate)
                        self.sink.write(placed)
                        self._written_end = max(self._written_end, item.end_sample + offset)
                    if utterance.first_write_at is None:
                        utterance.first_write_at = time.monotonic()
                    end = max(end, item.end_sample)
                elif offset is None:
                    pending.append(item)
                else:
                    self._feed(item, offset, utterance, gen)
                    end = max(end, math.ceil(getattr(item, "end", item.start) * self.sample_rate))
        finally:
            close = getattr(stream, "close", None)
            if close is not None:
                close()
        with self._lock:
            if gen != self._gen:
                return
            if offset is None:
                offset = self._place(utterance)
                for event in pending:
                    self._feed(event, offset, utterance, gen)
                    end = max(end, math.ceil(getattr(event, "end", event.start) * self.sample_rate))
            utterance.end_sample = offset + end
            with self._mapper_lock:
                self.mapper.finish(utterance.end_sample / self.sample_rate)
            release = getattr(self.sink, "release", None)
            if release is not None:
                release()

    def _place(self, utterance: Utterance) -> int:
        """The session sample where this utterance's audio starts."""
        with self._lock:
            next_free = getattr(self.sink, "next_free_sample", None)
            if next_free is not None:
                offset = int(next_free())
            else:
                offset = max(self._written_end, math.ceil(self.sink.clock.now() * self.sample_rate))
            utterance.start_sample = offset
            hold = getattr(self.sink, "hold", None)
            if hold is not None:
                hold(offset)
            return offset

    def _wait_for_room(self, gen: int) -> bool:
        wait = getattr(self.sink, "wait_for_room", None)
        while not self._stop.is_set() and gen == self._gen:
            sink_error = getattr(self.sink, "error", None)
            if sink_error is not None:
                raise sink_error
            if wait is not None:
                if wait(self.config.buffer_ahead, 0.05):
                    return True
            elif self._written_end / self.sample_rate - self.sink.clock.now() <= self.config.buffer_ahead:
                return True
            else:
                time.sleep(0.01)
        return False

    def _feed(self, event: Event, offset: int, utterance: Utterance, gen: int) -> None:
        shifted = _shift(event, offset / self.sample_rate)
        with self._mapper_lock:
            if gen != self._gen:
                return
            self.mapper.feed(shifted)
        kind = "word" if isinstance(shifted, Word) else "emotion" if isinstance(shifted, Emotion) else None
        if kind is not None:
            with self._lock:
                heapq.heappush(self._timed, (shifted.start, next(self._order), kind, utterance, shifted))

    # --- render loop -------------------------------------------------------------------
    def _render_loop(self, ready: threading.Event | None, until: Callable[[], bool] | None = None) -> None:
        renderer, animator = self.renderer, self.animator
        try:
            if renderer is not None and animator is not None:
                try:
                    renderer.open(Scene(parts=animator.topology(), duration=None))
                except StageError as exc:
                    raise StageError(f"{exc}; set renderer.use: null to run without a window") from None
                except Exception as exc:
                    name = type(renderer).__name__
                    raise StageError(
                        f"renderer {name} could not open: {type(exc).__name__}: {exc};"
                        " set renderer.use: null to run without a window"
                    ) from None
        except StageError as exc:
            self._fail(exc)
            if ready is not None:
                ready.set()
                return
            raise
        if ready is not None:
            ready.set()
        try:
            self._frames(until)
        except StageError as exc:
            self._fail(exc)
        except Exception as exc:
            self._fail(StageError(f"render loop failed: {type(exc).__name__}: {exc}"))
        finally:
            if renderer is not None:
                try:
                    renderer.close()
                except Exception as exc:
                    log.warning("renderer close failed: %s", exc)

    def _frames(self, until: Callable[[], bool] | None) -> None:
        renderer, clock = self.renderer, self.sink.clock
        media_at = getattr(clock, "media_at", None)
        fps = self.config.fps or float(getattr(getattr(renderer, "config", None), "fps", 0) or 60.0)
        period = 1.0 / fps
        measured = self.config.compensation is None
        next_frame = time.monotonic()
        last_advance = last_forget = -math.inf
        while not self._stop.is_set() and self.error is None:
            if until is not None and until():
                break
            sampled = time.monotonic()
            now = clock.now()
            self._tick(now)
            if now - last_advance >= 0.03:
                with self._mapper_lock:
                    self.mapper.advance(now + self.config.horizon)
                last_advance = now
            if now - last_forget >= 1.0:
                with self._mapper_lock:
                    self.mapper.track.forget_before(now - self.config.history)
                last_forget = now
            drawn = now + self.compensation
            if renderer is not None and self.animator is not None:
                renderer.draw(self.animator.mesh_at(drawn), drawn)
                swap = getattr(renderer, "last_swap_time", None) or time.monotonic()
                if getattr(renderer, "should_close", False):
                    self._stop.set()
            else:
                swap = time.monotonic()
            heard = media_at(swap) if media_at is not None else clock.now()
            if measured:
                latency = swap - sampled + self.config.display_latency
                self.compensation += (latency - self.compensation) * (0.3 if self.frames < 10 else 0.05)
            if self.record_frames:
                self.frame_log.append((drawn, swap, heard))
            self.frames += 1
            next_frame += period
            delay = next_frame - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)
            elif delay < -period:
                next_frame = time.monotonic()

    def _tick(self, now: float) -> None:
        """Utterance starts and ends, word and emotion events, as the audio reaches them."""
        sink_error = getattr(self.sink, "error", None)
        if sink_error is not None:
            raise sink_error
        with self._lock:
            for utterance in list(self._playing):
                start, end = utterance.start, utterance.end
                if not utterance._started and start is not None and now >= start:
                    utterance._started = True
                    utterance.state = "speaking"
                    self._emit("utterance_started", utterance)
                if end is not None and now >= end and utterance._started:
                    self._end(utterance, "done")
            while self._timed and self._timed[0][0] <= now:
                _, _, kind, utterance, event = heapq.heappop(self._timed)
                if not utterance.done():
                    self._emit(kind, utterance, event)
            if self._ease is not None and now > self._ease.t0 + self._ease.ease + 0.1:
                if self.animator is not None:
                    self.animator.bind(self._ease.new)
                self._ease = None

    # --- bookkeeping ---------------------------------------------------------------------
    def _end(self, utterance: Utterance, state: str, error: BaseException | None = None) -> None:
        with self._lock:
            if utterance.done():
                return
            utterance.state, utterance.error = state, error
            if utterance in self._playing:
                self._playing.remove(utterance)
            utterance._done.set()
            self._emit("utterance_finished", utterance)

    def _drain_queue(self) -> None:
        while True:
            try:
                utterance = self._queue.get_nowait()
            except queue.Empty:
                return
            self._end(utterance, "cancelled")

    def _fail(self, error: StageError) -> None:
        with self._lock:
            if self.error is None:
                self.error = error
                log.debug("live driver stopped: %s", error)
                self._emit("error", error)
            self._stop.set()
            fade_out = getattr(self.sink, "fade_out", None)
            if fade_out is not None and self._opened:
                try:
                    fade_out(self.config.fade)
                except Exception as exc:
                    log.debug("fade after failure: %s", exc)
            self._drain_queue()
            for utterance in list(self._playing):
                self._end(utterance, "failed", error)

    def _emit(self, name: str, *args: Any) -> None:
        if self._callbacks[name]:
            self._events.put((name, args))

    def _dispatch(self) -> None:
        while True:
            item = self._events.get()
            if item is None:
                return
            name, args = item
            for callback in self._callbacks[name]:
                try:
                    callback(*args)
                except Exception:
                    log.exception("live %s callback failed", name)

    def _spawn(self, target: Callable[[], None], name: str) -> threading.Thread:
        thread = threading.Thread(target=target, name=name, daemon=True)
        self._threads.append(thread)
        thread.start()
        return thread

    def _write_frame_log(self) -> None:
        if not self.config.frame_log:
            return
        with Path(self.config.frame_log).open("w", encoding="utf-8") as out:
            out.write(json.dumps({"kind": "frames", "compensation": self.compensation}) + "\n")
            for drawn, swap, heard in self.frame_log:
                out.write(json.dumps({"media": drawn, "swap": swap, "heard": heard}) + "\n")
