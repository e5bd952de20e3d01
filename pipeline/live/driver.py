"""The live driver: speak utterances as they come, draw the face at the time being heard.

Synthesis runs in a worker thread and streams into the sink's bounded buffer; the
sink is the clock. Each utterance is placed on one session timeline at the sample
where its audio starts in the sink, and its events are shifted there before the
mapper sees them, so the mapper, the track and the animator only ever know media
time. The render loop poses each frame before it is due for the media time heard when it
will show (`clock.now()` plus the time to the frame plus the compensation, the measured
time from the draw to the buffer swap), and draws it when it is due.

Its parts are the package's other modules (see pipeline/live/__init__.py): the speech
worker (speaker.py) streams each utterance onto the timeline, the frame loop (frames.py)
draws, the cue dispatcher (cues.py) calls back; this one is the API and keeps the threads,
the queue and the state they share.
"""

from __future__ import annotations

import itertools
import logging
import math
import queue
import threading
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from ..emotions import canonical_emotion, known_emotion_names
from ..errors import ConfigError, StageError
from ..events import Emotion
from ..profile import validate_section
from ..stages import Animator, AudioSink, Mapper, Renderer, Synthesizer
from ..text import MarkedText, parse_marked_text
from .callbacks import CALLBACKS, Callbacks
from .config import LiveConfig
from .cues import CueDispatcher
from .ease import EaseTrack
from .frames import FrameLoop
from .output import LiveOutput
from .speaker import SpeechWorker
from .utterance import Utterance, UtteranceState

if TYPE_CHECKING:
    from ..runner import Pipeline

__all__ = ["CALLBACKS", "LiveConfig", "LiveDriver", "Utterance"]

log = logging.getLogger(__name__)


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
        self.error: StageError | None = None
        self.interrupted_by_user = False
        """run() ended on Ctrl-C (everything is closed by then)."""
        self._callbacks = Callbacks()
        self._out = LiveOutput(sink, self.sample_rate)
        self._lock = threading.RLock()
        self._mapper_lock = threading.Lock()
        self._stop = threading.Event()
        self._frames = FrameLoop(renderer, animator, self.config, self._stop)
        self._queue: queue.Queue[Utterance] = queue.Queue()
        self._ids = itertools.count(1)
        self._playing: list[Utterance] = []
        self._cues = CueDispatcher(self._lock, self._playing, self._callbacks, self._end)
        self._gen = 0
        self._ease: EaseTrack | None = None
        self._threads: list[threading.Thread] = []
        self._loop_thread: threading.Thread | None = None
        self._last_advance = self._last_forget = -math.inf
        self._opened = False
        self._closed = False

    @classmethod
    def from_pipeline(cls, pipeline: Pipeline) -> LiveDriver:
        """The driver for a built pipeline, with the profile's `live:` section validated."""
        where = f"{pipeline.profile.path or pipeline.profile.name}: live"
        config = validate_section(LiveConfig, pipeline.profile.section("live"), where)
        return cls(
            pipeline.synthesizer,
            pipeline.mapper,
            pipeline.animator,
            pipeline.renderer,
            pipeline.audio,
            config,
        )

    # --- public API ----------------------------------------------------------------------
    def on(self, name: str, callback: Callable[..., Any]) -> Callable[..., Any]:
        """Register `callback` for one of CALLBACKS: utterance_started(u), utterance_finished(u),
        word(u, Word), emotion(u or None, Emotion), error(u or None, MimikaError): None when the
        driver stopped (then `error` is driver.error), else the one utterance that failed (the
        driver goes on). Returns it (a decorator too)."""
        return self._callbacks.on(name, callback)

    def say(self, text: str | MarkedText) -> Utterance:
        """Queue `text` (marked text) to be spoken after what is queued; returns its handle."""
        marked = text if isinstance(text, MarkedText) else parse_marked_text(text)
        utterance = Utterance(next(self._ids), marked, self.cancel)
        utterance.sample_rate = self.sample_rate
        if self.error is not None or self._closed:
            self._end(utterance, "failed", self.error or StageError("the live driver is closed"))
            return utterance
        with self._lock:
            utterance.generation = self._gen
            self._queue.put(utterance)
        return utterance

    def interrupt(self) -> None:
        """Stop speaking now: the audio fades out within `fade`, the face eases to neutral,
        and everything queued is cancelled."""
        with self._lock:
            self._gen += 1
            self._drain_queue()
            if self._opened:
                self._out.fade_out(self.config.fade)
            for utterance in list(self._playing):
                self._end(utterance, "cancelled")
            self._cues.clear()
            now = self.sink.clock.now()
            start = now + self.compensation
            with self._mapper_lock:
                # an ease still running is eased from; the links it has eased through go
                old = self._ease.settled(start) if self._ease is not None else self.mapper.track
                self.mapper = type(self.mapper)(self.mapper.config, self.mapper.context)
                # the fresh track is drawn from now on: its mapper writes nothing before now
                self.mapper.track.forget_before(now)
                self._ease = EaseTrack(old, self.mapper.track, start, self.config.ease)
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
        self._callbacks.emit("emotion", None, emotion)
        return emotion

    def cancel(self, utterance: Utterance) -> None:
        """Drop a queued utterance, or interrupt it if it is being spoken."""
        with self._lock:
            if utterance.done():
                return
            if utterance in self._playing:
                self.interrupt()
            else:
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
        self._out.open()
        self._opened = True
        if self.animator is not None:
            self.animator.bind(self.mapper.track)
        self._spawn(SpeechWorker(self).run, "mimika-synth")
        self._callbacks.start()
        # the clock looked up each time: the sink makes a new one when it opens
        self._spawn(lambda: self._cues.run(lambda: self.sink.clock.now(), self._stop), "mimika-cues")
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
        self._cues.wake()
        self._out.wake()
        current = threading.current_thread()
        for thread in self._threads:
            if thread is not current:
                thread.join(timeout=5.0)
        self._drain_queue()
        for utterance in list(self._playing):
            self._end(utterance, "cancelled" if self.error is None else "failed", self.error)
        if self._opened:
            self.sink.close()
        self._callbacks.close()
        self._frames.write_log()

    def __enter__(self) -> LiveDriver:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def underruns(self) -> int:
        return int(getattr(self.sink, "underruns", 0))

    @property
    def compensation(self) -> float:
        """Seconds the pose drawn is ahead of the clock (measured, unless the profile sets it)."""
        return self._frames.compensation

    @property
    def frames(self) -> int:
        return self._frames.frames

    @property
    def frame_log(self) -> list[tuple[float, float, float]]:
        """(media time drawn, swap time, media time heard at the swap) per frame, when recorded."""
        return self._frames.frame_log

    @property
    def record_frames(self) -> bool:
        return self._frames.record_frames

    @record_frames.setter
    def record_frames(self, value: bool) -> None:
        self._frames.record_frames = value

    # --- render loop -------------------------------------------------------------------
    def _render_loop(self, ready: threading.Event | None, until: Callable[[], bool] | None = None) -> None:
        self._frames.renderer, self._frames.animator = self.renderer, self.animator
        self._frames.serve(self.sink.clock, self._on_frame, self._fail, self._failed, ready, until)

    def _on_frame(self, now: float) -> None:
        """Each frame, before drawing: a failed device stops the loop, idle keys are written
        ahead, old keys go, an eased interrupt hands the face back to the mapper's track."""
        self._out.check()
        if now - self._last_advance >= 0.03:
            with self._mapper_lock:
                self.mapper.advance(now + self.config.horizon)
            self._last_advance = now
        if now - self._last_forget >= 1.0:
            with self._mapper_lock:
                self.mapper.track.forget_before(now - self.config.history)
            self._last_forget = now
        with self._lock:
            if self._ease is not None and now > self._ease.t0 + self._ease.ease + 0.1:
                if self.animator is not None:
                    self.animator.bind(self._ease.new)
                self._ease = None

    # --- bookkeeping ---------------------------------------------------------------------
    def _end(self, utterance: Utterance, state: UtteranceState, error: BaseException | None = None) -> None:
        with self._lock:
            if utterance.done():
                return
            if utterance in self._playing:
                self._playing.remove(utterance)
            utterance.finish(state, error)
            self._callbacks.emit("utterance_finished", utterance)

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
                self._callbacks.emit("error", None, error)
            self._stop.set()
            if self._opened:
                try:
                    self._out.fade_out(self.config.fade)
                except Exception as exc:
                    log.debug("fade after failure: %s", exc)
            self._drain_queue()
            for utterance in list(self._playing):
                self._end(utterance, "failed", error)

    def _failed(self) -> bool:
        return self.error is not None

    def _spawn(self, target: Callable[[], None], name: str) -> threading.Thread:
        thread = threading.Thread(target=target, name=name, daemon=True)
        self._threads.append(thread)
        thread.start()
        return thread
