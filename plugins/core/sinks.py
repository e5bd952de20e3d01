"""The `null` and `wav` audio sinks: the same clock interface as a sound card, without one.

Both are paced sinks (pipeline/sinks/placed.py): from open() their clock
runs at the wall clock's pace over one session timeline, consuming placed audio in
blocks as a sound card would, so a live driver on a machine with no audio device
still runs at speaking pace, counts late audio as underruns, and fades on interrupt
exactly as it would with sound. The offline driver ignores the clock.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mimika.pipeline.api import (
    AudioChunk,
    BuildContext,
    ConfigError,
    PacedSink,
    StageConfig,
    concat_chunks,
    write_wav,
)


class NullSink(PacedSink["NullSink.Config"]):
    """Discards the audio; counts it."""

    class Config(StageConfig):
        log: str | None = None
        """Write the block log (sample index, wall-paced DAC time) as JSON lines here on close."""

    @property
    def name(self) -> str:
        return "null"


class WavSink(PacedSink["WavSink.Config"]):
    """Writes every chunk it is given, at its place on the timeline, to a 16-bit WAV when closed."""

    class Config(StageConfig):
        path: str = "out.wav"
        log: str | None = None

    def __init__(self, config: WavSink.Config | None = None, context: BuildContext | None = None) -> None:
        super().__init__(config, context)
        self.path: Path = self.context.resolve(self.config.path)
        self._chunks: list[AudioChunk] = []
        self._faded_at: int | None = None

    @property
    def name(self) -> str:
        return "wav"

    def open(self, sample_rate: int) -> None:
        if not self.path.parent.is_dir():
            raise ConfigError(f"audio.path: folder {self.path.parent} does not exist")
        super().open(sample_rate)
        self._chunks = []

    def _place(self, chunk: AudioChunk) -> None:
        super()._place(chunk)
        self._chunks.append(chunk)

    def _fade(self, seconds: float) -> int:
        """Fade as played; the file keeps what was heard (the interrupted rest is cut)."""
        end = super()._fade(seconds)
        fade = max(1, end - (self.buffer.cursor if self.buffer is not None else end))
        kept: list[AudioChunk] = []
        for chunk in self._chunks:
            if chunk.start_sample >= end:
                continue
            samples = chunk.samples[: max(0, end - chunk.start_sample)].astype(np.float32, copy=True)
            k = np.arange(chunk.start_sample, chunk.start_sample + len(samples))
            ramp = np.clip((end - k - 1) / fade, 0.0, 1.0).astype(np.float32)
            samples *= np.where(k >= end - fade, ramp, np.float32(1.0))
            kept.append(AudioChunk(samples, chunk.start_sample, chunk.sample_rate))
        self._chunks = kept
        return end

    def close(self) -> None:
        if self.sample_rate and self.buffer is not None:
            write_wav(self.path, self._chunks, self.sample_rate)
            self._chunks = []
        super().close()
        self.sample_rate = 0

    def samples(self) -> np.ndarray:
        return concat_chunks(self._chunks)
