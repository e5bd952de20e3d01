"""The `null` and `wav` audio sinks: the same clock interface as a sound card, without one.

The null sink's clock is paced by the wall clock from the first write, clamped to
the audio it was given, so a live driver on a machine with no audio device still
runs at speaking pace and never shows a pose ahead of its sound.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.audio import write_wav
from pipeline.clock import WallClock
from pipeline.errors import ConfigError
from pipeline.events import AudioChunk
from pipeline.stages import AudioSink, StageConfig


class _PacedClock:
    """Wall-clock media time that starts with the first sample and stops at the last one written."""

    def __init__(self) -> None:
        self._wall = WallClock()
        self.started = False
        self.written_until = 0.0

    def start(self) -> None:
        if not self.started:
            self._wall.start()
            self.started = True

    def now(self) -> float:
        return min(self._wall.now(), self.written_until) if self.started else 0.0


class NullSink(AudioSink):
    """Discards the audio; counts it."""

    def __init__(self, config=None, context=None) -> None:
        super().__init__(config, context)
        self.clock = _PacedClock()
        self.sample_rate = 0
        self.samples_written = 0

    def open(self, sample_rate: int) -> None:
        self.sample_rate = sample_rate

    def write(self, chunk: AudioChunk) -> None:
        self.clock.start()
        self.samples_written = max(self.samples_written, chunk.end_sample)
        self.clock.written_until = self.samples_written / chunk.sample_rate


class WavSink(NullSink):
    """Writes every chunk it is given to a 16-bit WAV file when closed."""

    class Config(StageConfig):
        path: str = "out.wav"

    def __init__(self, config=None, context=None) -> None:
        super().__init__(config, context)
        self.path: Path = self.context.resolve(self.config.path)
        self._chunks: list[AudioChunk] = []

    def open(self, sample_rate: int) -> None:
        super().open(sample_rate)
        if not self.path.parent.is_dir():
            raise ConfigError(f"audio.path: folder {self.path.parent} does not exist")
        self._chunks = []

    def write(self, chunk: AudioChunk) -> None:
        super().write(chunk)
        self._chunks.append(chunk)

    def close(self) -> None:
        if self.sample_rate:
            write_wav(self.path, self._chunks, self.sample_rate)
            self._chunks = []
            self.sample_rate = 0

    def samples(self) -> np.ndarray:
        from pipeline.audio import concat_chunks

        return concat_chunks(self._chunks)
