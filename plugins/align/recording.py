"""The `recording` synthesizer: a recording speaks, with events aligned to it.

    synthesizer: {use: recording, path: hello.wav, text: "Hello [joy] there."}

The text said to `synthesize()` is aligned with the recording when it has words (so
`mimika render "Hello [joy] there." --set synthesizer.use=recording --set
synthesizer.path=hello.wav -o out.mp4` is the one-step render), else `text` from the
profile, else the phones are recognized. The audio is then streamed in `chunk_ms` chunks
with each event before the chunk it starts in, as the replay synthesizer does.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from pydantic import Field, PositiveFloat

from mimika.pipeline.api import (
    AudioChunk,
    BuildContext,
    ConfigError,
    Event,
    MarkedText,
    StageConfig,
    Synthesizer,
    TextError,
    Timing,
    parse_marked_text,
)

from .aligner import METHODS, align
from .decode import check_speech, load_audio


class RecordingSynthesizer(Synthesizer["RecordingSynthesizer.Config"]):
    emits = frozenset({"phoneme", "word", "mark", "emotion"})
    timing: Timing = "aligned"

    class Config(StageConfig):
        path: str
        """The recording (WAV, FLAC, MP3, Ogg ...), relative to the profile."""
        text: str | None = None
        """What it says (marked text), when the text given to speak is empty."""
        language: str = "en-us"
        """An espeak voice or language: English aligns with PocketSphinx, others by espeak+DTW."""
        method: str = Field("auto", pattern="^(" + "|".join(METHODS) + ")$")
        chunk_ms: PositiveFloat = 20.0

    def __init__(
        self, config: RecordingSynthesizer.Config | None = None, context: BuildContext | None = None
    ) -> None:
        super().__init__(config, context)
        cfg = self.config
        path = self.context.resolve(cfg.path)
        self.samples, self.sample_rate = load_audio(path)
        check_speech(self.samples, self.sample_rate, path)
        self.default_text = _parse(cfg.text, "synthesizer.text") if cfg.text else None

    def synthesize(self, text: MarkedText) -> Iterator[AudioChunk | Event]:
        cfg = self.config
        if isinstance(text, str):
            text = _parse(text, "text")
        said = text if text.text.strip() else self.default_text
        result = align(self.samples, self.sample_rate, said, cfg.language, cfg.method)
        return self._stream(list(result.events))

    def _stream(self, events: list[Event]) -> Iterator[AudioChunk | Event]:
        step = max(1, round(self.sample_rate * self.config.chunk_ms / 1000.0))
        audio = self.samples.astype(np.float32, copy=False)
        index = 0
        for start in range(0, len(audio), step):
            chunk = AudioChunk(audio[start : start + step], start, self.sample_rate)
            while index < len(events) and events[index].start < chunk.end:
                yield events[index]
                index += 1
            yield chunk
        yield from events[index:]


def _parse(text: str, where: str) -> MarkedText:
    try:
        return parse_marked_text(text)
    except TextError as exc:
        raise ConfigError(f"{where}: {exc}") from None
