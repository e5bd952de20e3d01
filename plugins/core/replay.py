"""The `replay` synthesizer: streams a recorded transcription as if it were being spoken.

Chunks and events come interleaved in audio order, exactly as recorded, so a test
runs the whole pipeline with no synthesizer and no sound card.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

from pydantic import PositiveFloat

from mimika.pipeline.api import (
    AudioChunk,
    BuildContext,
    ConfigError,
    Event,
    MarkedText,
    StageConfig,
    Synthesizer,
    Transcript,
    check_regular_file,
    confine_audio,
    events_end,
    load_transcript,
    pick_format,
    read_wav,
)

AUDIO_SLACK_SECONDS = 0.05
"""How far a transcript may run past its WAV (or a recorded header's duration differ from it):
the rounding of hand-made and exported files, never a missing piece of audio."""


class ReplaySynthesizer(Synthesizer["ReplaySynthesizer.Config"]):
    timing = "recorded"

    class Config(StageConfig):
        transcript: str
        """Path of the transcription (any registered format)."""
        audio: str | None = None
        """A WAV to play with it; overrides the one the transcription names."""
        format: str | None = None
        chunk_ms: PositiveFloat = 20.0
        allow_outside_audio: bool = False
        """Follow a WAV the transcription names outside its own folder (off: a received file
        must not pick any WAV on the machine)."""

    def __init__(
        self, config: ReplaySynthesizer.Config | None = None, context: BuildContext | None = None
    ) -> None:
        super().__init__(config, context)
        self.path = self.context.resolve(self.config.transcript)
        self.transcript = self._load()
        self.alphabet = self.transcript.alphabet
        self.sample_rate = self.transcript.sample_rate
        self.audio = None
        audio_path: Path | None
        if self.config.audio:
            audio_path = self.context.resolve(self.config.audio)
        else:
            audio_path = confine_audio(self.transcript, self.path, self.config.allow_outside_audio)
        if audio_path is not None:
            self.audio, self.sample_rate = read_wav(audio_path)
            self._check_audio(audio_path)

    def _check_audio(self, audio_path: Path) -> None:
        """The WAV must cover the transcription: a shorter one would silently cut the face off,
        and a recorded pair whose header disagrees with its WAV is not a pair."""
        assert self.audio is not None
        seconds = len(self.audio) / self.sample_rate
        events_until = events_end(self.transcript.events)
        if not len(self.audio) and self.transcript.events:
            raise ConfigError(f"{audio_path}: the WAV holds no samples, but {self.path} has events")
        if events_until > seconds + AUDIO_SLACK_SECONDS:
            raise ConfigError(
                f"{audio_path}: the WAV lasts {seconds:.2f} s, but {self.path}'s events run to"
                f" {events_until:.2f} s (a WAV that does not go with this transcription?)"
            )
        claimed = self.transcript.duration
        recorded_pair = self._format_name == "mimika" and not self.config.audio
        if recorded_pair and claimed is not None and abs(claimed - seconds) > AUDIO_SLACK_SECONDS:
            raise ConfigError(
                f"{self.path}: duration: the header says {claimed:.2f} s, but {audio_path}"
                f" lasts {seconds:.2f} s (the two files are not one recording)"
            )

    def _load(self) -> Transcript:
        path = self.path
        check_regular_file(path, "synthesizer.transcript")
        formats = {}
        if self.context.registry is not None:
            formats = {
                name: reg.factory for name, reg in self.context.registry.items["transcript_format"].items()
            }
        if not formats:
            from mimika.pipeline.api import MimikaFormat

            formats = {"mimika": MimikaFormat()}
        self._format_name = pick_format(path, formats, self.config.format).name
        return load_transcript(path, formats, self.config.format)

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
