"""The listener stage: capture, barge-in gating and the thread; a subclass recognizes.

`start(on_event, sink)` opens the section's source and runs one thread that takes 10 ms
frames, asks the EchoGate (when `sink`, the live sink Mimika speaks through, is given)
whether each is the user's voice or Mimika's own, and hands the recognizer the frame, or
silence in its place while only Mimika is heard. Frames wait `lookback` frames while
Mimika speaks, so that the ones that made a barge-in are recognized as they were heard.
Events go to `on_event` on this thread: keep it quick.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable
from typing import Any, ClassVar, Generic, Literal, cast

import numpy as np
from pydantic import Field

from mimika.pipeline.api import BuildContext, ConfigT, MimikaError, StageConfig

from .blocks import FRAME, RATE, Block, Source
from .echo import EchoGate, OutputReference
from .events import BargeIn, Ended, ListenEvent
from .sources import open_source

log = logging.getLogger(__name__)

EventCallback = Callable[[ListenEvent], None]


class ListenerConfig(StageConfig):
    """What every listener's section may hold: where the audio comes from, and barge-in."""

    source: Literal["auto", "pulse", "sounddevice", "wav"] = "auto"
    """auto (pulse, else sounddevice), pulse, sounddevice, or wav (a file, for tests)."""
    device: str | None = None
    """The microphone: a PulseAudio source name (`pactl list short sources`) or a PortAudio
    device; None takes the default."""
    server: str | None = None
    """PulseAudio server address (unix:/path); None: the session's."""
    path: str | None = None
    """The WAV file of source wav."""
    realtime: bool = True
    """Source wav: hand the file over at the pace it would be spoken (false: at once)."""
    barge_in: bool = True
    """Interrupt Mimika when the user speaks over it."""
    echo_margin: float = Field(2.0, ge=1.0, le=100.0)
    """While Mimika speaks, the user's voice must be this many times louder than the loudest
    echo of it that can be reaching the microphone."""
    echo_delay: float = Field(0.3, ge=0.0, le=2.0)
    """Longest path from the loudspeaker back to the microphone, in seconds (the audio
    stacks' latencies and the room)."""
    echo_gain: float = Field(1.0, gt=0.0, le=10.0)
    """Largest echo level relative to the output (1: the microphone never hears Mimika
    louder than it plays); the gain actually used is learnt below this."""
    onset: float = Field(0.04, ge=0.01, le=0.5)
    """Seconds of the user's voice over the echo that make a barge-in."""
    keep_audio: float = Field(0.0, ge=0.0, le=600.0)
    """Seconds of captured audio kept in memory, for measurements (tools/bench_listen.py)."""


class Listener(ABC, Generic[ConfigT]):
    kind: ClassVar[str] = "listener"
    Config: ClassVar[type[StageConfig]] = ListenerConfig
    config: ConfigT

    def __init__(self, config: ConfigT | None = None, context: BuildContext | None = None) -> None:
        self.config = config if config is not None else cast(ConfigT, self.Config())
        self.context = context or BuildContext()
        self.source: Source | None = None
        self.reference: OutputReference | None = None
        self.gate: EchoGate | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._on_event: EventCallback = lambda event: None
        self._user = False
        """The user is talking over Mimika (since a barge-in): nothing is gated."""
        self._user_since = 0.0
        self._captured: deque[Block] = deque()
        self._kept = 0
        self.barge_ins: list[BargeIn] = []
        self._frames: queue.Queue[tuple[np.ndarray, float] | None] = queue.Queue()
        """Gated frames on their way from the capture thread to the recognizer's."""

    # --- what a recognizer provides -------------------------------------------------------
    @abstractmethod
    def is_speech(self, frame: np.ndarray) -> bool:
        """The VAD's verdict on one 10 ms int16 frame (on the capture thread)."""

    @abstractmethod
    def recognize(self, frame: np.ndarray, captured: float) -> None:
        """Take one frame (silence where it was gated); emit SpeechStarted, Partial, Final
        (on the recognizer's thread)."""

    def in_utterance(self) -> bool:
        """The recognizer is inside an utterance now."""
        return False

    def finish(self) -> None:
        """The input ended: finish any utterance in progress."""

    # --- running ----------------------------------------------------------------------------
    def start(self, on_event: EventCallback, sink: Any = None, source: Source | None = None) -> None:
        """Open the source and listen in a thread; `sink` is the live sink Mimika speaks
        through (its writes are watched for barge-in gating), or None. `source`: audio from
        elsewhere instead of the section's (a web page's microphone)."""
        cfg = cast(ListenerConfig, self.config)
        path = self.context.resolve(cfg.path) if cfg.path else None
        self.source = source or open_source(
            cfg.source, path, cfg.device, cfg.server, cfg.realtime, "listener"
        )
        if sink is not None:
            self.reference = OutputReference(sink)
        if sink is not None:
            self.gate = EchoGate(self.reference, cfg.echo_margin, cfg.echo_delay, cfg.onset, cfg.echo_gain)
        self._on_event = on_event
        self._thread = threading.Thread(target=self._run, name="mimika-listen", daemon=True)
        self._thread.start()

    def emit(self, event: ListenEvent) -> None:
        if event.kind == "final":
            self._user = False
        try:
            self._on_event(event)
        except Exception:  # a consumer's bug must not stop listening
            log.exception("listener event handler failed")

    def close(self) -> None:
        """Stop listening and release the source; safe to call twice."""
        self._stop.set()
        source = self.source
        if source is not None:
            source.close()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=3.0)
        if self.reference is not None:
            self.reference.detach()
            self.reference = None

    def join(self, timeout: float | None = None) -> bool:
        """Wait for the listening thread to end (a WAV source's end); True when it has."""
        if self._thread is None:
            return True
        self._thread.join(timeout)
        return not self._thread.is_alive()

    def captured_audio(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What `keep_audio` kept: int16 samples, each block's first index, its capture time."""
        blocks = list(self._captured)
        if not blocks:
            return np.zeros(0, np.int16), np.zeros(0, np.int64), np.zeros(0)
        sizes = np.array([len(b.samples) for b in blocks])
        starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        return np.concatenate([b.samples for b in blocks]), starts, np.array([b.captured for b in blocks])

    # --- the thread -----------------------------------------------------------------------
    def _run(self) -> None:
        """Capture and gate here; recognize on a thread of its own, so that a decoder slowed
        by a loaded machine never delays a barge-in (the queue between them is unbounded:
        the recognizer catches up when the machine does)."""
        error: list[str] = []
        recognizer = threading.Thread(
            target=self._recognize_all, args=(error,), name="mimika-recognize", daemon=True
        )
        recognizer.start()
        try:
            self._listen()
        except MimikaError as exc:
            error.append(str(exc))
        except Exception as exc:  # a device or recognizer failure ends listening, in one line
            log.debug("listener failed", exc_info=True)
            error.append(f"listener failed: {type(exc).__name__}: {exc}")
        self._frames.put(None)
        recognizer.join()
        self.emit(Ended(time.monotonic(), error[0] if error else None))

    def _recognize_all(self, error: list[str]) -> None:
        try:
            while (item := self._frames.get()) is not None:
                if not error:
                    self.recognize(*item)
            self.finish()
        except Exception as exc:  # the recognizer failed: listening ends, in one line
            log.debug("recognizer failed", exc_info=True)
            error.append(f"listener failed: {type(exc).__name__}: {exc}")
            self._stop.set()
            while self._frames.get() is not None:  # drain until the reader stops
                pass

    def _listen(self) -> None:
        cfg = cast(ListenerConfig, self.config)
        keep = int(cfg.keep_audio * RATE)
        lookback = (self.gate.onset_frames + 2) if self.gate is not None else 0
        pending: deque[tuple[np.ndarray, float, bool]] = deque()
        silence = np.zeros(FRAME, np.int16)
        carry = np.zeros(0, np.int16)
        carry_time = 0.0
        assert self.source is not None
        while not self._stop.is_set():
            block = self.source.read()
            if block is None:
                break
            if keep:
                self._keep(block, keep)
            data = np.concatenate([carry, block.samples]) if len(carry) else block.samples
            first = carry_time if len(carry) else block.captured
            whole = len(data) // FRAME * FRAME
            for offset in range(0, whole, FRAME):
                frame = data[offset : offset + FRAME]
                captured = first + offset / RATE
                active = self._gate(frame, captured, pending)
                pending.append((frame, captured, active and not self._user and not self._users_frame()))
                while pending and (not active or len(pending) > lookback):
                    real, when, gated = pending.popleft()
                    self._frames.put((silence if gated else real, when))
            carry = data[whole:]
            carry_time = first + whole / RATE
        while pending:
            real, when, gated = pending.popleft()
            self._frames.put((silence if gated else real, when))

    def _users_frame(self) -> bool:
        """Inside an utterance, a frame louder than the echo it could hold is heard as it is
        (the user went on speaking as Mimika started); one the echo explains is silenced, so
        that Mimika's own voice, once a scrap of it slipped through, cannot hold the
        recognizer in an utterance for as long as it speaks."""
        return self.in_utterance() and (self.gate is None or self.gate.over_echo)

    def _gate(self, frame: np.ndarray, captured: float, pending: deque) -> bool:
        """Whether Mimika's voice may be in this frame; raises a barge-in when the user's is too."""
        if self.gate is None:
            return False
        level = float(np.sqrt(np.mean((frame.astype(np.float32) / 32768.0) ** 2)))
        active, barge, onset = self.gate.frame(level, self.is_speech(frame), captured)
        if self._user and not self.in_utterance() and captured - self._user_since > 1.5:
            self._user = False  # a barge-in the recognizer never found speech in
        if barge and not self._user and cast(ListenerConfig, self.config).barge_in:
            self._user, self._user_since = True, captured
            for i, (real, when, _) in enumerate(pending):  # recognized as heard, not as silence
                pending[i] = (real, when, False)
            event = BargeIn(onset, time.monotonic())
            self.barge_ins.append(event)
            self.emit(event)
        return active

    def _keep(self, block: Block, keep: int) -> None:
        self._captured.append(block)
        self._kept += len(block.samples)
        while self._kept - len(self._captured[0].samples) >= keep:
            self._kept -= len(self._captured.popleft().samples)
