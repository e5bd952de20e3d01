"""The `replay` synthesizer: streams a recorded transcription as if it were being spoken.

Chunks and events come interleaved in audio order, exactly as recorded, so a test
runs the whole pipeline with no synthesizer and no sound card.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

from pydantic import PositiveFloat

from pipeline.audio import read_wav
from pipeline.errors import ConfigError
from pipeline.events import AudioChunk, Event
from pipeline.stages import StageConfig, Synthesizer
from pipeline.text import MarkedText
from pipeline.transcript import Transcript, pick_format


class ReplaySynthesizer(Synthesizer):
    timing = "recorded"

    class Config(StageConfig):
        transcript: str
        """Path of the transcription (any registered format)."""
        audio: str | None = None
        """A WAV to play with it; overrides the one the transcription names."""
        format: str | None = None
        chunk_ms: PositiveFloat = 20.0

    def __init__(self, config=None, context=None) -> None:
        super().__init__(config, context)
        self.transcript = self._load()
        self.alphabet = self.transcript.alphabet
        self.sample_rate = self.transcript.sample_rate
        self.audio = None
        audio_path = (
            self.context.resolve(self.config.audio) if self.config.audio else self.transcript.audio_path
        )
        if audio_path is not None:
            self.audio, self.sample_rate = read_wav(audio_path)

    def _load(self) -> Transcript:
        path = self.context.resolve(self.config.transcript)
        if not Path(path).is_file():
            raise ConfigError(f"synthesizer.transcript: {path} does not exist")
        formats = {}
        if self.context.registry is not None:
            formats = {
                name: reg.factory for name, reg in self.context.registry.items["transcript_format"].items()
            }
        if not formats:
            from pipeline.transcript import MimikaFormat

            formats = {"mimika": MimikaFormat()}
        return pick_format(path, formats, self.config.format).read(path)

    @property
    def duration(self) -> float:
        if self.audio is not None:
            return len(self.audio) / self.sample_rate
        return self.transcript.end_time()

    def synthesize(self, text: MarkedText) -> Iterator[AudioChunk | Event]:
        events = list(self.transcript.events)
        next_event = 0
        if self.audio is not None:
            step = max(1, round(self.sample_rate * self.config.chunk_ms / 1000.0))
            for start in range(0, len(self.audio), step):
                chunk = AudioChunk(self.audio[start : start + step], start, self.sample_rate)
                while next_event < len(events) and events[next_event].start < chunk.end:
                    yield events[next_event]
                    next_event += 1
                yield chunk
        yield from events[next_event:]
