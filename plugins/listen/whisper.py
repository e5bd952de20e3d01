"""The `whisper` listener: PocketSphinx's endpointer finds the utterances, Whisper hears them.

Whisper decodes a whole utterance at a time, so a partial is the growing utterance
decoded again (every `partials` seconds while the user speaks, skipped while frames
wait for the decoder; one caught in a loop is not decoded again), and the final transcript
is the whole one decoded at its end. That decode starts early: when the voice pauses for
`speculate` seconds, the utterance so far is decoded on a thread of its own while the
endpointer waits out its silence window; if no speech came since, the end of speech finds
its transcript ready (the same audio but for trailing silence, so the same words).
The voice activity for barge-in and the echo gate is the endpointer's VAD, as in the
pocketsphinx listener: it finds utterances as well here, and costs nothing beside
Whisper (docs/listening.md has the figures).
"""

from __future__ import annotations

import collections
import threading
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Literal

import numpy as np
from pydantic import Field

from mimika.pipeline.api import BuildContext

from .blocks import FRAME, RATE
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
        speculate: float = Field(0.08, ge=0.0, le=3.0)
        """Seconds of pause after which the utterance so far is decoded ahead of the end of
        speech (0: only at the end, after the endpointer's `silence` window)."""

    def __init__(
        self, config: WhisperListener.Config | None = None, context: BuildContext | None = None
    ) -> None:
        super().__init__(config, context)
        cfg = self.config
        self.recognizer = WhisperRecognizer(
            cfg.model, cfg.language, cfg.beam_size, cfg.compute_type, cfg.threads, self.context.resolve
        )
        self._speech: list[bytes] = []
        from pocketsphinx import Vad

        self._pause_vad = Vad(cfg.vad, RATE, FRAME / RATE)
        """Its own VAD on the decoder's thread (the capture thread has the other)."""
        self._pause_rng = np.random.default_rng(2)
        self._ahead_rng = np.random.default_rng(3)
        window = int((cfg.silence + 0.2) * RATE / FRAME) + 1
        self._recent: collections.deque[tuple[int, np.ndarray]] = collections.deque(maxlen=window)
        """(stream sample, frame) of the last frames: where an utterance begins, before the
        endpointer says so."""
        self._heard: list[np.ndarray] = []
        """The utterance's frames as they come (the endpointer hands them on a window late)."""
        self._paused = 0
        self._ahead: Future[str] | None = None
        self._executor = ThreadPoolExecutor(1, thread_name_prefix="mimika-whisper-ahead")
        self.finals_ahead = 0
        """How many final transcripts were decoded ahead of the end of speech."""
        self._one_decode = threading.Lock()
        """One decode at a time (a partial and the decode ahead): two at once share the cores
        and slow each other, and a fresh-clone run saw the word error rate move with them."""

    def recognize(self, frame: np.ndarray, captured: float) -> None:
        self._recent.append((self._stream_samples, frame))
        if self.in_utterance():
            self._heard.append(frame)
        super().recognize(frame, captured)
        if not self.in_utterance() or self.config.speculate <= 0:
            return
        if self._pause_vad.is_speech(self._dithered(frame, self._pause_rng)):
            self._paused, self._ahead = 0, None  # more speech: a decode ahead is stale
            return
        self._paused += 1
        if self._ahead is None and self._paused == max(1, round(self.config.speculate * RATE / FRAME)):
            audio = np.concatenate(self._heard) if self._heard else np.zeros(0, np.int16)
            # the pause the endpointer would have kept after the last word, so that the decode
            # ahead hears what the final decode would (cut 80 ms after it, "noon" was "whom it")
            # dithered, as the endpointer's speech is: on exact zeros Whisper invents words
            tail = np.zeros(round(self.config.silence * RATE), np.int16)
            audio = np.frombuffer(self._dithered(np.concatenate([audio, tail]), self._ahead_rng), "<i2")
            self._ahead = self._executor.submit(
                self._decode_samples, audio.astype(np.float32) / 32768.0, False
            )

    def begin_utterance(self) -> None:
        self._speech = []
        start = int(float(self.endpointer.speech_start) * RATE)
        self._heard = [frame for at, frame in self._recent if at + len(frame) > start]
        self._paused, self._ahead = 0, None

    def close(self) -> None:
        super().close()
        self._executor.shutdown(wait=True, cancel_futures=True)

    def feed(self, speech: bytes) -> None:
        self._speech.append(speech)

    def partial_due(self) -> bool:
        spoken = sum(len(b) for b in self._speech) / 2 / RATE
        ahead = self._ahead is not None and not self._ahead.done()
        return spoken >= MIN_PARTIAL_SECONDS and self._frames.qsize() <= BACKLOG_FRAMES and not ahead

    def hypothesis(self) -> str:
        return self._decode(quick=True)

    def transcript(self) -> str:
        ahead, self._ahead = self._ahead, None
        self.finals_ahead += ahead is not None
        text = ahead.result() if ahead is not None else self._decode(quick=False)
        self._speech, self._heard = [], []
        return text

    def _decode(self, quick: bool) -> str:
        samples = np.frombuffer(b"".join(self._speech), dtype="<i2").astype(np.float32) / 32768.0
        return self._decode_samples(samples, quick)

    def _decode_samples(self, samples: np.ndarray, quick: bool) -> str:
        with self._one_decode:
            return plain_words(self.recognizer(samples, RATE, quick))
