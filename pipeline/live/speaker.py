"""The live driver's speech worker: one thread that takes queued utterances and streams each
onto the session timeline, placed at the sample where its audio starts in the sink, its
events shifted there and fed to the mapper, its words and emotions cued for the callbacks.

It works on its driver's state (the queue, the timeline's output, the generation an
interrupt bumps, the locks) and never outlives it.
"""

from __future__ import annotations

import contextlib
import logging
import math
import queue
import time
from typing import TYPE_CHECKING

from ..errors import ConfigError, MimikaError, StageError
from ..events import AudioChunk, Emotion, Event, Word, shift
from ..limits import limit
from .synthesis import UtteranceFailed, synthesis_stream
from .utterance import Utterance

if TYPE_CHECKING:
    from .driver import LiveDriver

log = logging.getLogger(__name__)


class SpeechWorker:
    """Synthesis for one LiveDriver, on the thread that calls run()."""

    def __init__(self, driver: LiveDriver) -> None:
        self.driver = driver

    def run(self) -> None:
        """Speak queued utterances until the driver stops."""
        while not self.driver._stop.is_set():
            try:
                utterance = self.driver._queue.get(timeout=0.05)
            except queue.Empty:
                continue
            if utterance.state != "queued":
                continue
            try:
                self._speak(utterance)
            except StageError as exc:
                self.driver._fail(exc)
            except Exception as exc:
                name = type(self.driver.synthesizer).__name__
                why = f"{type(exc).__name__}: {exc}"
                self.driver._fail(StageError(f"synthesizer {name} failed mid-utterance: {why}"))

    def _speak(self, utterance: Utterance) -> None:
        """Stream one utterance onto the timeline: placed at its first audio, written while
        there is room, its events fed shifted; a refusal by the synthesizer fails it alone.
        One an interrupt overtook ends cancelled, whenever the interrupt came."""
        with self.driver._lock:
            gen = self.driver._gen
            if utterance.generation != gen:  # interrupted while it was being taken off the queue
                self.driver._end(utterance, "cancelled")
                return
            self.driver._playing.append(utterance)
        try:
            self._stream(utterance, gen)
        finally:
            if gen != self.driver._gen:
                self.driver._end(utterance, "cancelled")

    def _stream(self, utterance: Utterance, gen: int) -> None:
        offset: int | None = None
        pending: list[Event] = []
        end = 0
        failure: MimikaError | None = None
        cap = limit("max_utterance_seconds")
        stream = synthesis_stream(self.driver.synthesizer, utterance.text, self.driver.sample_rate)
        with contextlib.closing(stream):
            try:
                for item in stream:
                    if gen != self.driver._gen or self.driver._stop.is_set():
                        return
                    if _past(item, cap):  # cut off: the audio up to the cap plays, nothing after
                        if not isinstance(item, AudioChunk):
                            continue
                        failure = ConfigError(
                            f"utterance {utterance.id} is longer than {cap:g} s (max_utterance_seconds; "
                            "set MIMIKA_MAX_UTTERANCE_SECONDS to raise it): cut off there"
                        )
                        item = _cut(item, cap)
                        if not len(item.samples):
                            break
                    if isinstance(item, AudioChunk):
                        if offset is None:
                            offset = self._place(utterance)
                        placed = AudioChunk(item.samples, item.start_sample + offset, item.sample_rate)
                        self._hear(placed, gen)  # before the events it sounds under, as offline
                        for event in pending:  # those that came before the first audio
                            self._feed(event, offset, utterance, gen)
                        pending.clear()
                        if not self._wait_for_room(gen):
                            return
                        with self.driver._lock:
                            if gen != self.driver._gen:
                                return
                            self.driver._out.write(placed)
                        if utterance.first_write_at is None:
                            utterance.first_write_at = time.monotonic()
                        end = max(end, item.end_sample)
                    elif offset is None:
                        pending.append(item)
                    else:
                        self._feed(item, offset, utterance, gen)
                        end = max(end, math.ceil(item.end * self.driver.sample_rate))
                    if failure is not None:
                        break
            except UtteranceFailed as failed:
                failure = failed.error
        with self.driver._lock:
            if gen != self.driver._gen:
                return
            if offset is None and failure is None:
                offset = self._place(utterance)
                for event in pending:
                    self._feed(event, offset, utterance, gen)
                    end = max(end, math.ceil(event.end * self.driver.sample_rate))
            if offset is not None:  # what was written plays out, the face settles after it
                utterance.end_sample = offset + end
                self.driver._cues.wake()
                with self.driver._mapper_lock:
                    self.driver.mapper.finish(utterance.end_sample / self.driver.sample_rate)
                self.driver._out.release()
            if failure is not None:
                log.debug("utterance %d failed: %s", utterance.id, failure)
                self.driver._callbacks.emit("error", utterance, failure)
                self.driver._end(utterance, "failed", failure)

    def _place(self, utterance: Utterance) -> int:
        """Put the utterance on the timeline: where its audio starts, returned."""
        with self.driver._lock:
            offset = self.driver._out.next_free()
            utterance.start_sample = offset
            self.driver._out.hold(offset)
        self.driver._cues.wake()
        return offset

    def _hear(self, chunk: AudioChunk, gen: int) -> None:
        with self.driver._mapper_lock:
            if gen == self.driver._gen:
                self.driver.mapper.hear(chunk)

    def _wait_for_room(self, gen: int) -> bool:
        while not self.driver._stop.is_set() and gen == self.driver._gen:
            if self.driver._out.wait_for_room(self.driver.config.buffer_ahead, 0.05):
                return True
        return False

    def _feed(self, event: Event, offset: int, utterance: Utterance, gen: int) -> None:
        shifted = shift(event, offset / self.driver.sample_rate)
        with self.driver._mapper_lock:
            if gen != self.driver._gen:
                return
            self.driver.mapper.feed(shifted)
        kind = "word" if isinstance(shifted, Word) else "emotion" if isinstance(shifted, Emotion) else None
        if kind is not None:
            self.driver._cues.add(shifted.start, kind, utterance, shifted)


def _past(item: AudioChunk | Event, seconds: float) -> bool:
    """Whether a synthesizer's item (utterance time) ends after an utterance's cap."""
    if isinstance(item, AudioChunk):
        return item.end_sample > seconds * item.sample_rate
    return item.end > seconds


def _cut(chunk: AudioChunk, seconds: float) -> AudioChunk:
    """The part of `chunk` before `seconds` (utterance time)."""
    keep = max(0, round(seconds * chunk.sample_rate) - chunk.start_sample)
    return AudioChunk(chunk.samples[:keep], chunk.start_sample, chunk.sample_rate)
