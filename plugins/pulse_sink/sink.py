"""The `pulse` sink: a native PulseAudio stream with a deep buffer that stays rewritable.

A live face needs two things of its audio that pull apart on a busy machine: a deep
device buffer, so that a scheduling stall of a hundred milliseconds is not heard as a
gap, and a quick response, so that an interrupt fades within 30 ms and a new utterance
starts at once. The server's queue gives both: it holds `buffer` seconds (silence
between utterances), and whatever of it has not been heard yet can be rewritten in
place (`pa_stream_write` with a seek). So an utterance starts, and an interrupt
fades, `margin` after the sample being heard, wherever the queue's end is.

Stream sample k is session sample k: the stream is written contiguously from 0.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from typing import Any

import numpy as np
from pydantic import Field

from mimika.pipeline.api import (
    AudioChunk,
    BuildContext,
    PlacedSink,
    PlaybackBuffer,
    StageConfig,
    StageError,
    fade_ramp,
)

from .libpulse import Connection, PulseError

log = logging.getLogger(__name__)

READ_EVERY = 0.004
"""Seconds between readings of the server's clock (each takes libpulse's lock)."""

NULL_HINT = "set audio.use: null in the profile (or --set audio.use=null) to run without sound"


class SentAudio:
    """The last samples handed to the server, by session sample: what a rewrite starts from."""

    def __init__(self, capacity: int) -> None:
        self._ring = np.zeros(1 << max(10, math.ceil(math.log2(capacity))), np.float32)
        self.end = 0

    def store(self, start: int, samples: np.ndarray) -> None:
        index = np.arange(start, start + len(samples)) & (len(self._ring) - 1)
        self._ring[index] = samples
        self.end = max(self.end, start + len(samples))

    def copy(self, start: int, stop: int) -> np.ndarray:
        """Samples `start` to `stop`; all of them must still be in the ring."""
        assert self.end - start <= len(self._ring), "rewrite reaches back past what was kept"
        return self._ring[np.arange(start, stop) & (len(self._ring) - 1)]


class PulseSink(PlacedSink["PulseSink.Config"]):
    """Plays through PulseAudio (or PipeWire's pulse server); `server: auto` falls back to the
    `sounddevice` sink when no server answers."""

    class Config(StageConfig):
        server: str = "auto"
        """"auto" (the session's server, as PULSE_SERVER or the desktop says; falls back to
        the sounddevice sink when there is none) or a server address (unix:/path, tcp:host)."""
        sink: str | None = None
        """A sink name as `pactl list short sinks` gives it; None takes the server's default."""
        buffer: float = Field(0.5, ge=0.02, le=2.0)
        """Seconds queued at the server for this stream: the longest stall ridden out. The
        sink renders only one request (10 ms) ahead of it, so nearly all of it can be rewritten."""
        margin: float = Field(0.008, ge=0.002, le=0.1)
        """Rewrites (a new utterance, an interrupt's fade) begin this long after the sample
        being heard: the server's timing estimate and its rewind need this much."""
        warmup_timeout: float = Field(3.0, ge=0)
        """How long open() waits for the server to start taking audio (a null sink that was
        idle keeps a stale schedule of up to two seconds; a sound card starts at once)."""
        lead: float = Field(0.025, ge=0.0, le=0.5)
        """A new utterance starts this much after the margin, time for its first chunk to
        be synthesized before its place is heard."""
        log: str | None = None
        """Write the block log (sample index, DAC time) as JSON lines here on close."""

    def __init__(self, config: PulseSink.Config | None = None, context: BuildContext | None = None) -> None:
        super().__init__(config, context)
        self._connection: Connection | None = None
        self._sent = SentAudio(1)
        self._scratch = np.zeros(0, np.float32)
        self._ready = threading.Event()
        self._taking = threading.Event()
        """Set at each request: the server is consuming."""
        self._unheard: deque[tuple[int, int]] = deque()
        """Blocks handed to the server and not yet heard (for the block log)."""
        self._read_at = -math.inf
        self._placed_end = 0
        """End of the audio placed so far (written over the queue or into the buffer)."""
        self.callbacks = 0

    @property
    def name(self) -> str:
        return "pulse"

    # --- PlacedSink -------------------------------------------------------------------------
    def _start(self) -> None:
        buffer = self.buffer
        assert buffer is not None, "open() makes the buffer before it starts the stream"
        server = None if self.config.server == "auto" else self.config.server
        rate = self.sample_rate
        self._sent = SentAudio(int(2 * self.config.buffer * rate) + rate)
        self._margin = math.ceil(self.config.margin * rate)
        self.guard_samples = math.ceil(self.config.lead * rate)
        self._ready.clear()
        self._unheard.clear()
        self._read_at = -math.inf
        self._placed_end = 0
        try:
            self._connection = Connection(
                rate,
                self.config.buffer,
                0.01,
                self._on_request,
                self._on_underflow,
                self._on_failure,
                server=server,
                sink=self.config.sink,
            )
        except PulseError as exc:
            if server is None and self.config.sink is None:
                instead = "playing through the 'sounddevice' sink (device 'auto')"
                fallback = self._sibling_sink("sounddevice")
                return self._fall_back(fallback, f"PulseAudio: {exc}", instead)
            where = f"server '{server}'" if server else "the default server"
            raise StageError(f"audio 'pulse': {where}: {exc}; {NULL_HINT}") from None
        connection = self._connection
        with connection.locked():
            self.device_name = connection.device_name()
            self._ready.set()
            self._on_request(connection.writable_bytes())  # asked for before we were ready
            self._taking.clear()
        if not self._taking.wait(self.config.warmup_timeout):
            log.debug(
                "audio: pulse sink %s took no audio within %.1f s",
                self.device_name,
                self.config.warmup_timeout,
            )
        self.clock._pump = self._read_clock
        self._read_clock()
        with connection.locked():
            self.latency = (buffer.cursor - (connection.heard_sample() or 0.0)) / rate
        log.debug("audio: pulse sink %s, %d Hz, %.0f ms queued", self.device_name, rate, 1e3 * self.latency)

    def _stop(self) -> None:
        self.clock._pump = None  # a late clock reading must not reach a closed connection
        if self._connection is not None and self._ready.is_set():
            self._read_clock(final=True)
        connection, self._connection = self._connection, None
        self._ready.clear()
        if connection is not None:
            connection.close()

    # --- the clock: the server's reading of what is heard now ----------------------------
    def _read_clock(self, final: bool = False) -> None:
        """Anchor the clock on the server's playback time (interpolated by libpulse), at
        most every few ms; log each block as it starts to be heard, timed by the reading
        nearest to it rather than by a forecast made when it was queued (the server's
        estimate moves when a sink changes its latency, as when a recorder connects)."""
        connection, buffer = self._connection, self.buffer
        now = time.monotonic()
        if connection is None or buffer is None or (now - self._read_at < READ_EVERY and not final):
            return
        try:
            with connection.locked():  # also what keeps _unheard in step with _on_request
                heard = connection.heard_sample()
                now = time.monotonic()
                if heard is None:
                    return
                self._read_at = now
                self.clock.reading(heard, now, buffer.cursor)
                log, unheard, rate = self.clock.log, self._unheard, self.sample_rate
                while unheard and (unheard[0][0] <= heard or final):
                    start, frames = unheard.popleft()
                    if log is not None:
                        log.append((start, frames, now + (start - heard) / rate))
        except PulseError:  # closed meanwhile
            return

    # --- the mainloop's thread (its lock held) ------------------------------------------
    def _sibling_sink(self, name: str) -> PlacedSink[Any]:
        """Another plugin's sink, found through the registry (never by importing it); it must
        be a placed sink, whose buffer and clock this one can take over."""
        from mimika.pipeline.api import load_registry

        registry = self.context.registry or load_registry()
        sink = registry.get("audio", name).factory(None, self.context)
        if not isinstance(sink, PlacedSink):
            raise StageError(f"audio 'pulse': the '{name}' sink it falls back to is not a placed sink")
        return sink

    def _on_request(self, nbytes: int) -> None:
        """The server has room: hand it the next block from the buffer, silence where empty.
        An exception must not escape into libpulse (ctypes would print it and go on), so
        it stops playback with one line instead."""
        try:
            self._hand_over(nbytes)
        except Exception as exc:
            self.error = StageError(f"audio 'pulse': handing audio to the server failed: {exc}")
            if self.buffer is not None:
                self.buffer.wake()

    def _hand_over(self, nbytes: int) -> None:
        connection, buffer = self._connection, self.buffer
        if connection is None or buffer is None or not self._ready.is_set():
            return
        frames = nbytes // 4
        if frames <= 0:
            return
        if len(self._scratch) != frames:
            self._scratch = np.zeros(frames, np.float32)
        start = buffer.read_into(self._scratch)
        try:
            connection.write(self._scratch, start)
        except PulseError as exc:  # the stream is going away; its state callback says why
            log.debug("audio: pulse write failed: %s", exc)
            return
        self._sent.store(start, self._scratch)
        if self.clock.log is not None:
            self._unheard.append((start, frames))
        self.callbacks += 1
        self._taking.set()

    def _on_underflow(self) -> None:
        self.device_underflows += 1

    def _on_failure(self) -> None:
        self.error = StageError(f"audio server connection lost ('{self.device_name}'); {NULL_HINT}")
        if self.buffer is not None:
            self.buffer.wake()

    # --- rewriting what the server holds ------------------------------------------------
    def _playing(self) -> tuple[Connection, PlaybackBuffer] | None:
        """The connection and buffer while this sink plays itself (open, not fallen back), else None."""
        connection, buffer = self._connection, self.buffer
        if self._fallback is None and connection is not None and buffer is not None:
            return connection, buffer
        return None

    def _earliest_rewrite(self, connection: Connection, buffer: PlaybackBuffer) -> int:
        """The first sample that may still be replaced: `margin` after the one being heard."""
        heard = connection.heard_sample()
        return (math.ceil(heard) if heard is not None else buffer.cursor) + self._margin

    def next_free_sample(self) -> int:
        playing = self._playing()
        if playing is None:
            return super().next_free_sample()
        connection, buffer = playing
        try:
            with connection.locked():  # _placed_end is never behind the buffer's end
                earliest = self._earliest_rewrite(connection, buffer)
                return max(self._placed_end, earliest + self.guard_samples)
        except PulseError:  # closed meanwhile
            return super().next_free_sample()

    def _place(self, chunk: AudioChunk) -> None:
        """What falls before the buffer's read position replaces the queued silence at the
        server (if not heard yet); the rest waits in the buffer as with any placed sink."""
        playing = self._playing()
        if playing is None:
            return super()._place(chunk)
        connection, buffer = playing
        if self.error is not None:
            raise self.error
        try:
            with connection.locked():
                self._placed_end = max(self._placed_end, chunk.end_sample)
                self.samples_written = max(self.samples_written, chunk.end_sample)
                cursor = buffer.cursor
                if chunk.start_sample < cursor:
                    first = max(chunk.start_sample, self._earliest_rewrite(connection, buffer))
                    buffer.late_samples += max(0, min(first, chunk.end_sample) - chunk.start_sample)
                    if first < min(cursor, chunk.end_sample):
                        region = self._sent.copy(first, cursor)
                        part = chunk.samples[first - chunk.start_sample : cursor - chunk.start_sample]
                        region[: len(part)] = part
                        self._rewrite(connection, first, region)
                    rest = max(0, cursor - chunk.start_sample)
                    chunk = AudioChunk(chunk.samples[rest:], chunk.start_sample + rest, chunk.sample_rate)
                if len(chunk.samples):
                    super()._place(chunk)
        except PulseError as exc:  # closed or refused meanwhile
            raise StageError(f"audio 'pulse': {exc}; {NULL_HINT}") from None

    def _fade(self, seconds: float) -> int:
        playing = self._playing()
        if playing is None:
            return super()._fade(seconds)
        connection, buffer = playing
        fade = math.ceil(seconds * self.sample_rate)
        try:
            with connection.locked():
                first, cursor = self._earliest_rewrite(connection, buffer), buffer.cursor
                if first >= cursor:  # nothing handed on is still unheard: fade in the buffer
                    self._placed_end = buffer.fade_out(fade)
                    return self._placed_end
                region = self._sent.copy(first, cursor)
                faded = min(fade, len(region))
                region[:faded] *= fade_ramp(0, faded, fade)
                region[faded:] = 0.0
                self._rewrite(connection, first, region)
                buffer.fade_out(fade, ramp_start=first)
                # the sound ends with the fade, or earlier if it was ending anyway
                self._placed_end = min(self._placed_end, first + fade)
                return self._placed_end
        except PulseError:  # closed meanwhile
            return super()._fade(seconds)

    def _rewrite(self, connection: Connection, first: int, region: np.ndarray) -> None:
        """Replace the server's queue from `first` up to the buffer's read position."""
        region = np.ascontiguousarray(region, np.float32)
        connection.write(region, first)
        self._sent.store(first, region)

    def hold(self, from_sample: int) -> None:
        """Nothing to hold: a block read before the synthesizer got there is rewritten when
        the audio comes, so only audio later than the margin (late samples) is lost."""

    def release(self) -> None:
        """See hold()."""
