"""Barge-in that Mimika's own voice cannot trigger: the microphone against what was played.

The sink knows what it plays and when: `OutputReference` observes the live sink's writes (and
its fades, so an interrupted sentence stops counting) and keeps the loudness of every
10 ms of the session timeline. Its clock turns a microphone frame's capture time into
the media time being heard then. `EchoGate` compares each frame with the loudest output
that could be reaching the microphone at that moment (the output `delay` seconds
before, up to just after, times the echo's gain): while Mimika speaks, a frame is the
user's only when it is `margin` times louder than that, and the VAD calls it speech;
`onset` seconds of such frames in a row are a barge-in. The echo's gain is learnt from
the microphone while Mimika speaks (a high quantile of its ratio to the output over the last two seconds), so a
quiet loudspeaker lets a quiet user interrupt; it never exceeds `max_gain`.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np

BLOCK_SECONDS = 0.01
SILENT = 1e-3
"""RMS below this (-60 dBFS) is no output at all."""
LOOK_AHEAD = 0.05
"""Seconds after the media time heard at a frame's capture that still count as reaching it
(the clock and the capture times each err by a few milliseconds)."""
LEARN_QUANTILE = 0.98
"""The echo's gain is this quantile of microphone/output ratios, not their maximum: one
misplaced frame must not make the user shout for the next seconds."""
MIN_GAIN = 0.02
RESYNC = 0.5
"""Seconds after a dropout (frames of exact zeros: an underrun in the path, a machine stall)
during which the gate assumes the worst again, and relearns the echo's path."""
EARLY = 0.3
"""The echo may seem to come up to this much before its output: capture times come from the
audio stack's latency report, and the sink's clock from its own; each may be off a little."""
LEARN_FIRST = 50
"""Frames of echo (0.5 s) before its path is first learnt; until then the gate assumes the worst."""
LEARN_EVERY = 25
NEAR = 0.03
"""Half the window around the learnt delay whose loudest output the echo is expected from."""
TAIL = 0.1
"""The reverberant tail: this fraction (-20 dB) of the loudest output of the last `delay` s."""
ECHO_CORRELATION = 0.5
"""Correlation of microphone and output loudness below which no echo path is learnt."""
ONSET_GUARD = EARLY
"""Seconds after Mimika starts speaking again (after `delay` s of silence) during which the gate
assumes the worst and looks `EARLY` s ahead: the sink's clock may place a new utterance's first
samples a little late, and its echo then came before the output the gate expected it from (a
false barge-in at the start of a reply)."""


class OutputReference:
    """The loudness of what the sink was given, per 10 ms of media time."""

    def __init__(self, sink: Any, seconds: float = 120.0) -> None:
        self.sink = sink
        self._lock = threading.Lock()
        self._rate = 0
        self._block = 1
        self._ring = np.zeros(int(seconds / BLOCK_SECONDS), np.float32)
        self._written = 0
        """End (session sample) of what was written and not faded."""
        observe = getattr(sink, "observe", None)  # live sinks (pipeline.sinks.PlacedSink) have it
        self.detach: Callable[[], None] = observe(self) if observe is not None else lambda: None

    def played(self, chunk: Any) -> None:
        self._store(chunk.start_sample, np.asarray(chunk.samples, np.float32), int(chunk.sample_rate))

    def faded(self, end_sample: int) -> None:
        with self._lock:
            if self._rate and end_sample < self._written:  # what was queued after the fade is gone
                first, last = math.ceil(end_sample / self._block), self._written // self._block + 1
                self._clear(first, last)
                self._written = end_sample

    def _store(self, start: int, samples: np.ndarray, rate: int) -> None:
        with self._lock:
            if rate != self._rate:
                self._rate, self._block = rate, max(1, round(rate * BLOCK_SECONDS))
                self._ring[:] = 0
            first = start // self._block
            stop = start + len(samples)
            padded = np.zeros((math.ceil(stop / self._block) - first) * self._block, np.float32)
            padded[start - first * self._block : stop - first * self._block] = samples
            energy = np.sqrt(np.mean(padded.reshape(-1, self._block) ** 2, axis=1))
            index = np.arange(first, first + len(energy)) % len(self._ring)
            if start % self._block:  # the first block is shared with the chunk before
                energy[0] = max(float(energy[0]), float(self._ring[index[0]]))
            self._ring[index] = energy
            self._written = max(self._written, stop)

    def _clear(self, first: int, last: int) -> None:
        if last > first:
            index = np.arange(first, min(last, first + len(self._ring))) % len(self._ring)
            self._ring[index] = 0.0

    def media_at(self, captured: float) -> float:
        """Media time being heard at monotonic time `captured` (near now)."""
        clock = self.sink.clock
        return float(clock.now()) - (time.monotonic() - captured)

    def levels(self, media_times: np.ndarray) -> np.ndarray:
        """The 10 ms RMS of the output at each of `media_times` (0 where nothing was written)."""
        with self._lock:
            if not self._rate:
                return np.zeros(len(media_times))
            index = np.floor(np.asarray(media_times) / BLOCK_SECONDS).astype(np.int64)
            values = self._ring[index % len(self._ring)].astype(np.float64)
            values[(index < 0) | (index * BLOCK_SECONDS * self._rate >= self._written)] = 0.0
            return values

    def loudest(self, start: float, stop: float) -> float:
        """The highest 10 ms RMS of the output between media times `start` and `stop`."""
        with self._lock:
            if not self._rate:
                return 0.0
            last_written = self._written / self._rate
            if start > last_written:
                return 0.0
            first = max(0, int(start / BLOCK_SECONDS))
            last = int(min(stop, last_written) / BLOCK_SECONDS) + 1
            if last <= first:
                return 0.0
            last = min(last, first + len(self._ring))
            return float(self._ring[np.arange(first, last) % len(self._ring)].max())


class EchoGate:
    """Decides, frame by frame, whether the microphone hears the user over Mimika's voice.

    Until it has heard half a second of its echo it assumes the worst: any output of the
    last `delay` seconds may be reaching the microphone at `max_gain`. Then it learns the
    echo's path: its delay (where the microphone's loudness follows the output's best) and
    its gain (a high quantile of their ratio there), and expects the echo of the output
    that far back, plus a reverberant tail of the loudest output before it."""

    def __init__(
        self,
        reference: OutputReference | None,
        margin: float = 2.0,
        delay: float = 0.3,
        onset: float = 0.04,
        max_gain: float = 1.0,
        learn: float = 3.0,
    ) -> None:
        self.reference = reference
        self.margin, self.delay, self.max_gain = margin, delay, max_gain
        self.onset_frames = max(1, round(onset / BLOCK_SECONDS))
        self._history: deque[tuple[float, float]] = deque(
            maxlen=max(LEARN_FIRST, round(learn / BLOCK_SECONDS))
        )
        """(media time heard, microphone RMS) of frames while Mimika spoke and the user did not."""
        self._run = 0
        self._run_start = 0.0
        self._seen = 0
        self.gain = max_gain
        self._unsure_until = -math.inf
        self._quiet = True
        """No output could reach the microphone at the last frame."""
        self.over_echo = False
        """The last frame was louder than the echo it could hold: the user's voice may be in it."""
        self.echo_delay: float | None = None
        """The learnt delay of the echo path, seconds (None: not yet learnt)."""
        self.trace: list[tuple[float, float, float, float, bool]] | None = None
        """When a list: (capture time, frame RMS, expected echo, output loudness, VAD) per frame."""

    def speaking(self, captured: float) -> float:
        """How loud Mimika's voice may be at the microphone now, at the most (0: silent)."""
        if self.reference is None:
            return 0.0
        heard = self.reference.media_at(captured)
        ahead = LOOK_AHEAD if self.echo_delay is None else max(LOOK_AHEAD, NEAR - self.echo_delay)
        if captured < self._unsure_until:
            ahead = max(ahead, EARLY)
        return self.reference.loudest(heard - self.delay, heard + ahead)

    def expected(self, heard: float, loudest: float) -> float:
        """The echo's loudness expected in a frame heard at media time `heard`."""
        if self.echo_delay is None or self.reference is None:
            return self.max_gain * loudest
        at = heard - self.echo_delay
        direct = self.reference.loudest(at - NEAR, at + NEAR)
        return self.gain * (direct + TAIL * loudest)

    def frame(self, rms: float, is_speech: bool, captured: float) -> tuple[bool, bool, float]:
        """(output active, barge-in now, onset capture time) for one 10 ms frame."""
        loudest = self.speaking(captured)
        if loudest < SILENT or self.reference is None:
            self._run, self._quiet, self.over_echo = 0, True, True
            return False, False, 0.0
        if self._quiet:  # Mimika speaks again: where the clock puts it is unsure for a moment
            self._quiet = False
            self._unsure_until = max(self._unsure_until, captured + ONSET_GUARD)
            loudest = self.speaking(captured)
        heard = self.reference.media_at(captured)
        echo = self.expected(heard, loudest)
        if rms == 0.0 and echo > 10 * SILENT:  # exact silence where the echo should be: a dropout
            self._unsure_until = captured + RESYNC  # in the path, after which its delay may move
            self._history.clear()
        if captured < self._unsure_until:
            echo = self.max_gain * loudest
        if self.trace is not None:
            self.trace.append((captured, rms, echo, loudest, is_speech))
        self.over_echo = rms > self.margin * echo + SILENT
        if is_speech and self.over_echo:
            if self._run == 0:
                self._run_start = captured
            self._run += 1
            if self._run >= self.onset_frames:
                self._run = 0
                return True, True, self._run_start
            return True, False, 0.0
        self._run = 0
        self._history.append((heard, rms))
        self._seen += 1
        if len(self._history) >= LEARN_FIRST and self._seen % LEARN_EVERY == 0:
            self._learn()
        return True, False, 0.0

    def _learn(self) -> None:
        """The delay at which the microphone's loudness follows the output's best, and the
        echo's gain there."""
        assert self.reference is not None
        heard, mic = (np.array(column) for column in zip(*self._history, strict=True))
        best, best_score = None, ECHO_CORRELATION
        for delay in np.arange(-EARLY, self.delay + 1e-9, BLOCK_SECONDS):
            out = self.reference.levels(heard - delay)
            if out.std() < SILENT or mic.std() < SILENT:
                continue
            score = float(np.corrcoef(out, mic)[0, 1])
            if score > best_score:
                best, best_score = float(delay), score
        if best is None or not -EARLY + BLOCK_SECONDS / 2 < best < self.delay - BLOCK_SECONDS / 2:
            return  # no clear echo path (the microphone hears no Mimika, or much else), or one
            # at the edge of the search, where the true one may lie beyond: keep the last
        self.echo_delay = best
        near = np.array([self.reference.loudest(t - best - NEAR, t - best + NEAR) for t in heard])
        tail = np.array([self.reference.loudest(t - self.delay, t + LOOK_AHEAD) for t in heard])
        basis = near + TAIL * tail
        usable = basis > 10 * SILENT
        if usable.sum() >= LEARN_FIRST // 2:
            level = float(np.quantile(mic[usable] / basis[usable], LEARN_QUANTILE))
            self.gain = min(self.max_gain, max(MIN_GAIN, level))
