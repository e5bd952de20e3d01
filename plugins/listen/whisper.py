"""The `whisper` listener: PocketSphinx's endpointer finds the utterances, Whisper hears them.

Whisper decodes a whole utterance at a time, so a partial is the growing utterance
decoded again (every `partials` seconds while the user speaks, skipped while frames
wait for the decoder; one caught in a loop is not decoded again), and the final transcript
is the whole one decoded at its end.
The voice activity for barge-in and the echo gate is the endpointer's VAD, as in the
pocketsphinx listener: it finds utterances as well here, and costs nothing beside
Whisper (docs/listening.md has the figures).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from mimika.pipeline.api import BuildContext

from .blocks import RATE
from .endpointed import EndpointedConfig, EndpointedListener
from .whisper_model import WhisperRecognizer, plain_words

MIN_PARTIAL_SECONDS = 0.5
"""Less speech than this gives no partial: Whisper guesses wildly on a syllable."""
BACKLOG_FRAMES = 20
"""A partial waits while more 10 ms frames than this queue for the decoder."""


class WhisperListener(EndpointedListener["WhisperListener.Config"]):
    class Config(EndpointedConfig):
        model: str = "tiny.en"
        """A model size (tiny.en, base.en, small ...: tiny.en ships in the whisper extra, others
        faster-whisper downloads once) or the path of a CTranslate2 Whisper folder."""
        language: str = "en"
        """What a multilingual model listens for (an English-only model ignores it)."""
        beam_size: int = Field(1, ge=1, le=10)
        """1 decodes greedily (fastest); 5 is Whisper's own default."""
        compute_type: Literal["int8", "int8_float32", "float32"] = "int8"
        """CTranslate2's weights on the CPU: int8 is the fastest here and as accurate on these tests."""
        threads: int = Field(0, ge=0, le=64)
        """Decoder threads (0: CTranslate2's default, one per core)."""
        partials: float = Field(0.5, ge=0.05)
        """Seconds between partial transcripts while the user speaks (each decodes it again)."""

    def __init__(
        self, config: WhisperListener.Config | None = None, context: BuildContext | None = None
    ) -> None:
        super().__init__(config, context)
        cfg = self.config
        self.recognizer = WhisperRecognizer(
            cfg.model, cfg.language, cfg.beam_size, cfg.compute_type, cfg.threads, self.context.resolve
        )
        self._speech: list[bytes] = []

    def begin_utterance(self) -> None:
        self._speech = []

    def feed(self, speech: bytes) -> None:
        self._speech.append(speech)

    def partial_due(self) -> bool:
        spoken = sum(len(b) for b in self._speech) / 2 / RATE
        return spoken >= MIN_PARTIAL_SECONDS and self._frames.qsize() <= BACKLOG_FRAMES

    def hypothesis(self) -> str:
        return self._decode(quick=True)

    def transcript(self) -> str:
        text = self._decode(quick=False)
        self._speech = []
        return text

    def _decode(self, quick: bool) -> str:
        samples = np.frombuffer(b"".join(self._speech), dtype="<i2").astype(np.float32) / 32768.0
        return plain_words(self.recognizer(samples, RATE, quick))
