"""A listener whose utterances PocketSphinx's endpointer finds; a subclass decodes them.

The endpointer (WebRTC's VAD over a sliding window) says where speech starts and ends
in the 10 ms frames; this class turns that into SpeechStarted, Partial (every
`partials` seconds while the user speaks) and Final events, with the capture times of
the utterance's first and last samples. What the words were is the decoder's: a
subclass starts an utterance, is fed its speech, and says its best guess so far and
its final transcript.
"""

from __future__ import annotations

import time
from abc import abstractmethod
from typing import Generic

import numpy as np
from pydantic import Field

from mimika.pipeline.api import BuildContext, ConfigError, ConfigT

from .base import Listener, ListenerConfig
from .blocks import FRAME, RATE
from .events import Final, Partial, SpeechStarted

DITHER = 3
"""LSBs of seeded noise added to each frame: the front end loses its way on runs of exact
digital silence (the gated frames, a WAV's padding)."""


class EndpointedConfig(ListenerConfig):
    vad: int = Field(2, ge=0, le=3)
    """VAD aggressiveness, 0 (loose) to 3 (strict)."""
    silence: float = Field(0.3, ge=0.05, le=3.0)
    """Seconds the endpointer looks at to decide that speech started or ended."""
    ratio: float = Field(0.9, gt=0.0, lt=1.0)
    """Fraction of that window that must be speech (or silence) to change state."""
    partials: float = Field(0.25, ge=0.05)
    """Seconds between partial hypotheses while the user speaks."""


class EndpointedListener(Listener[ConfigT], Generic[ConfigT]):
    Config = EndpointedConfig

    def __init__(self, config: ConfigT | None = None, context: BuildContext | None = None) -> None:
        super().__init__(config, context)
        try:
            from pocketsphinx import Endpointer, Vad
        except ImportError:
            raise ConfigError(
                "the listener needs pocketsphinx's endpointer: pip install 'mimika[listen]'"
            ) from None
        cfg = self.endpointing
        self.endpointer = Endpointer(
            window=cfg.silence, ratio=cfg.ratio, vad_mode=cfg.vad, sample_rate=RATE, frame_length=FRAME / RATE
        )
        self.vad = Vad(cfg.vad, RATE, FRAME / RATE)
        self._rng = np.random.default_rng(0)
        self._vad_rng = np.random.default_rng(1)
        """The VAD runs on the capture thread, the decoder on its own: a generator each."""
        self._in_speech = False
        self._stream_samples = 0
        self._stream_origin: float | None = None
        """Capture time of stream sample 0 (the endpointer counts from there)."""
        self._last_partial = ""
        self._next_partial = 0.0

    @property
    def endpointing(self) -> EndpointedConfig:
        assert isinstance(self.config, EndpointedConfig)
        return self.config

    # --- what a decoder provides ----------------------------------------------------------
    @abstractmethod
    def begin_utterance(self) -> None:
        """A new utterance starts; forget the last one."""

    @abstractmethod
    def feed(self, speech: bytes) -> None:
        """More of the utterance: 16 kHz mono little-endian int16."""

    @abstractmethod
    def hypothesis(self) -> str:
        """The best guess so far of the utterance being spoken ("" for none)."""

    @abstractmethod
    def transcript(self) -> str:
        """The utterance ended: its words."""

    # --- the recognizer ---------------------------------------------------------------------
    def is_speech(self, frame: np.ndarray) -> bool:
        return bool(self.vad.is_speech(self._dithered(frame, self._vad_rng)))

    def in_utterance(self) -> bool:
        return self._in_speech

    def recognize(self, frame: np.ndarray, captured: float) -> None:
        if self._stream_origin is None:
            self._stream_origin = captured
        self._stream_samples += len(frame)
        speech = self.endpointer.process(self._dithered(frame))
        self._take(speech)

    def finish(self) -> None:
        if self._in_speech:
            self._take(self.endpointer.end_stream(bytes(2 * FRAME)), ended=True)  # (b"" overruns it)

    def _take(self, speech: bytes | None, ended: bool = False) -> None:
        if speech is None and not ended:
            return
        if not self._in_speech:
            self._in_speech = True
            self._last_partial, self._next_partial = "", time.monotonic() + self.endpointing.partials
            self.begin_utterance()
            self.emit(SpeechStarted(self._capture_time(self.endpointer.speech_start), time.monotonic()))
        if speech:
            self.feed(speech)
        if self.endpointer.in_speech and not ended:
            if time.monotonic() >= self._next_partial and self.partial_due():
                text = self.hypothesis()
                self._next_partial = time.monotonic() + self.endpointing.partials
                if text and text != self._last_partial:
                    self._last_partial = text
                    self.emit(Partial(text, time.monotonic()))
            return
        self._in_speech = False
        text = self.transcript()
        start = self._capture_time(self.endpointer.speech_start)
        end = self._capture_time(self.endpointer.speech_end) if not ended else self._capture_time(None)
        self.emit(Final(text, start, end, time.monotonic()))

    def partial_due(self) -> bool:
        """Whether a partial may be computed now (a slow decoder skips one while frames wait)."""
        return True

    def _capture_time(self, stream_seconds: float | None) -> float:
        origin = self._stream_origin or 0.0
        seconds = self._stream_samples / RATE if stream_seconds is None else float(stream_seconds)
        return origin + seconds

    def _dithered(self, frame: np.ndarray, rng: np.random.Generator | None = None) -> bytes:
        noise = (rng or self._rng).integers(-DITHER, DITHER + 1, len(frame))
        return np.clip(frame.astype(np.int32) + noise, -32768, 32767).astype("<i2").tobytes()
