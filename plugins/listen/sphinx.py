"""The `pocketsphinx` listener: PocketSphinx's endpointer finds utterances, its decoder
streams partial hypotheses and gives the final transcript. The en-us acoustic model,
language model and dictionary ship inside the pocketsphinx wheel.

The general language model (`model: default`) takes any English; `phrases` (or a JSGF
`grammar` file) limits it to what an assistant expects, which is much more accurate on
short commands and on synthetic voices (see docs/listening.md for the figures).
Decoding uses PocketSphinx's faster settings by default (`fast`): about a seventh of real
time here, so recognition keeps up on a loaded 2-core machine.
"""

from __future__ import annotations

import re
import time
from typing import Any

import numpy as np
from pydantic import Field

from mimika.pipeline.api import BuildContext, ConfigError

from .base import Listener, ListenerConfig
from .blocks import FRAME, RATE
from .events import Final, Partial, SpeechStarted

FAST = {"fwdflat": False, "bestpath": False, "maxhmmpf": 3000, "maxwpf": 5, "pl_window": 5, "topn": 2}
"""PocketSphinx's settings for speed (its docs' "faster decoding"): 5-7x less CPU, and on
these tests' speech no more errors."""
DITHER = 3
"""LSBs of seeded noise added to each frame: the front end loses its way on runs of exact
digital silence (the gated frames, a WAV's padding)."""


class SphinxListener(Listener["SphinxListener.Config"]):
    class Config(ListenerConfig):
        phrases: list[str] = Field(default_factory=list)
        """Recognize only these phrases (a grammar of alternatives); empty: any English."""
        grammar: str | None = None
        """A JSGF grammar file instead of the language model."""
        language_model: str | None = None
        """An n-gram language model file (ARPA or binary); default: the wheel's en-us."""
        dictionary: str | None = None
        """A pronunciation dictionary; default: the wheel's CMUdict."""
        vad: int = Field(2, ge=0, le=3)
        """VAD aggressiveness, 0 (loose) to 3 (strict)."""
        silence: float = Field(0.3, ge=0.05, le=3.0)
        """Seconds the endpointer looks at to decide that speech started or ended."""
        ratio: float = Field(0.9, gt=0.0, lt=1.0)
        """Fraction of that window that must be speech (or silence) to change state."""
        fast: bool = True
        """PocketSphinx's faster search settings."""
        partials: float = Field(0.25, ge=0.05)
        """Seconds between partial hypotheses while the user speaks."""

    def __init__(
        self, config: SphinxListener.Config | None = None, context: BuildContext | None = None
    ) -> None:
        super().__init__(config, context)
        from pocketsphinx import Endpointer, Vad

        cfg = self.config
        self.decoder = self._decoder()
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

    def _decoder(self) -> Any:
        from pocketsphinx import Decoder, get_model_path

        cfg = self.config
        options: dict[str, Any] = {
            "samprate": RATE,
            "loglevel": "FATAL",
            "hmm": get_model_path("en-us/en-us"),
        }
        options["dict"] = (
            str(self.context.resolve(cfg.dictionary))
            if cfg.dictionary
            else get_model_path("en-us/cmudict-en-us.dict")
        )
        if cfg.language_model:
            options["lm"] = str(self.context.resolve(cfg.language_model))
        if cfg.fast:
            options |= FAST
        if (cfg.phrases or cfg.grammar) and not cfg.language_model:
            options["lm"] = None
        try:
            decoder = Decoder(**options)
        except (RuntimeError, ValueError) as exc:
            raise ConfigError(f"listener: PocketSphinx refused its models ({exc})") from None
        if cfg.grammar:
            path = self.context.resolve(cfg.grammar)
            if not path.is_file():
                raise ConfigError(f"listener.grammar: {path}: file not found")
            try:
                decoder.add_jsgf_file("grammar", str(path))
            except (RuntimeError, ValueError) as exc:
                raise ConfigError(
                    f"listener.grammar: {path}: not a JSGF grammar PocketSphinx takes ({exc})"
                ) from None
            decoder.activate_search("grammar")
        elif cfg.phrases:
            decoder.add_jsgf_string("phrases", phrase_grammar(cfg.phrases, decoder))
            decoder.activate_search("phrases")
        return decoder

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
            self._last_partial, self._next_partial = "", time.monotonic() + self.config.partials
            self.decoder.start_utt()
            self.emit(SpeechStarted(self._capture_time(self.endpointer.speech_start), time.monotonic()))
        if speech:
            self.decoder.process_raw(speech)
        if self.endpointer.in_speech and not ended:
            if time.monotonic() >= self._next_partial:
                self._next_partial = time.monotonic() + self.config.partials
                hyp = self.decoder.hyp()
                text = hyp.hypstr.strip() if hyp is not None else ""
                if text and text != self._last_partial:
                    self._last_partial = text
                    self.emit(Partial(text, time.monotonic()))
            return
        self.decoder.end_utt()
        self._in_speech = False
        hyp = self.decoder.hyp()
        text = _clean(hyp.hypstr if hyp is not None else "")
        start = self._capture_time(self.endpointer.speech_start)
        end = self._capture_time(self.endpointer.speech_end) if not ended else self._capture_time(None)
        self.emit(Final(text, start, end, time.monotonic()))

    def _capture_time(self, stream_seconds: float | None) -> float:
        origin = self._stream_origin or 0.0
        seconds = self._stream_samples / RATE if stream_seconds is None else float(stream_seconds)
        return origin + seconds

    def _dithered(self, frame: np.ndarray, rng: np.random.Generator | None = None) -> bytes:
        noise = (rng or self._rng).integers(-DITHER, DITHER + 1, len(frame))
        return np.clip(frame.astype(np.int32) + noise, -32768, 32767).astype("<i2").tobytes()

    def close(self) -> None:
        super().close()


_NOISE = re.compile(r"\[\w+\]|<\w+>|\(\d+\)")


def _clean(text: str) -> str:
    """A hypothesis without PocketSphinx's fillers (<sil>, [NOISE]) and alternate marks (2)."""
    return " ".join(_NOISE.sub(" ", text).split())


def phrase_grammar(phrases: list[str], decoder: Any) -> str:
    """A JSGF grammar of `phrases`, each spoken alone, with optional silence around; a word
    the dictionary lacks is a one-line error naming it."""
    alternatives = []
    for i, phrase in enumerate(phrases):
        words = re.findall(r"[a-z']+", phrase.lower())
        if not words:
            raise ConfigError(f"listener.phrases[{i}]: {phrase!r} has no words")
        missing = [w for w in words if decoder.lookup_word(w) is None]
        if missing:
            raise ConfigError(f"listener.phrases[{i}]: '{missing[0]}' is not in the pronunciation dictionary")
        alternatives.append(" ".join(words))
    return (
        "#JSGF V1.0;\ngrammar mimika;\npublic <utterance> = "
        + " | ".join(f"( {a} )" for a in alternatives)
        + " ;\n"
    )
