"""The pyttsx3 synthesizer: the platform's own engine (SAPI5, NSSS, espeak), with estimated timing.

pyttsx3 hands back audio (save_to_file) and word callbacks that carry no audio
time, so the timing is derived: espeak-ng's text-to-phonemes (the registry's phonemizer) says
which phonemes, `align` says where, from the audio's speech/silence structure and
typical durations. Hence `timing = "estimated"`. The text is spoken a sentence at
a time, which streams, keeps memory flat, and lets each sentence's estimate start
from its own silence. Markers have no place in pyttsx3's plain text: emotions and
marks become events at the start of the word that follows them, breaks become
inserted silence. pyttsx3 engines are process-wide too: one synthesis at a time.
"""

from __future__ import annotations

import atexit
import contextlib
import difflib
import io
import logging
import os
import re
import tempfile
import threading
import wave
from collections.abc import Iterator
from typing import Any

import numpy as np
from pydantic import Field

from mimika.pipeline.api import (
    WORD_PATTERN,
    AudioChunk,
    BuildContext,
    ConfigError,
    Event,
    MarkedText,
    Phoneme,
    SpokenPiece,
    StageConfig,
    StageError,
    Synthesizer,
    Timing,
    Word,
    aligned_piece,
    match_word_groups,
    speakable_text,
    stream_pieces,
)

from .align import DEFAULT_MODEL, DurationModel, align, is_pause

log = logging.getLogger(__name__)

LOCK = threading.Lock()
"""pyttsx3 keeps one engine per driver per process; it is not safe to use from two threads."""

_CLAUSE_PUNCT = re.compile(r"[,;:.!?…—–()]")


class Pyttsx3Synthesizer(Synthesizer["Pyttsx3Synthesizer.Config"]):
    """pyttsx3's engine for audio; phoneme and word times are estimated (see the module doc)."""

    emits = frozenset({"phoneme", "word", "sentence", "mark", "emotion"})
    timing: Timing = "estimated"

    class Config(StageConfig):
        driver: str | None = None
        """pyttsx3 driver name (sapi5, nsss, espeak); default: the platform's."""
        voice: str | None = None
        """A voice id or name as pyttsx3 lists it (on espeak also a language like en-us)."""
        rate: int = Field(175, ge=50, le=500)
        """Words per minute."""
        volume: float = Field(1.0, ge=0.0, le=1.0)
        phoneme_voice: str | None = None
        """espeak-ng voice for text-to-phonemes; default: `voice` where espeak knows it, else en-us."""
        alphabet: str = Field("espeak", pattern="^(espeak|ipa)$")
        max_chars: int = Field(500_000, ge=1)
        timing: str = Field("estimated", pattern="^(estimated|aligned)$")
        """estimated: phonemes spread over the audio by typical durations (fast); aligned: espeak
        speaks each piece too and DTW carries its exact times onto the engine's audio
        (plugins/align)."""

    def __init__(
        self, config: Pyttsx3Synthesizer.Config | None = None, context: BuildContext | None = None
    ) -> None:
        super().__init__(config, context)
        cfg = self.config
        self.alphabet = cfg.alphabet
        self.timing = "aligned" if cfg.timing == "aligned" else "estimated"  # the pattern allows no other
        self.phonemizer = self.context.capability("phonemizer", "espeak")()
        self.aligner = self.context.capability("aligner", "espeak-dtw") if cfg.timing == "aligned" else None
        with LOCK:
            self.engine = _engine(cfg.driver)
            self._configure(check=True)
            probe = self._speak("a")
        self.sample_rate = probe[1]
        self.phoneme_voice = self._choose_phoneme_voice(cfg)
        self.durations: DurationModel = DEFAULT_MODEL
        """The duration model the estimate uses (tools/bench_synth.py swaps it to compare)."""
        self.snap = True
        """Step 3 of align: move boundaries to energy changes."""
        self.clause_pauses = True
        """Step 1 of align: give each clause its own stretch between the audio's pauses."""

    # engine ---------------------------------------------------------------------------------
    def _choose_phoneme_voice(self, cfg: Pyttsx3Synthesizer.Config) -> str:
        if cfg.phoneme_voice:
            self.phonemizer.phonemes("a", cfg.phoneme_voice)  # a ConfigError naming it, where unknown
            return cfg.phoneme_voice
        for name in (cfg.voice, *self._voice_languages()):
            if name and self.phonemizer.has_voice(name):
                return name
        return "en-us"

    def _voice_languages(self) -> list[str]:
        """The languages pyttsx3 lists for the configured voice, as espeak names them (en_US -> en-us)."""
        cfg = self.config
        found: list[str] = []
        with contextlib.suppress(Exception), LOCK:
            wanted = (cfg.voice or self.engine.getProperty("voice") or "").lower()
            for voice in self.engine.getProperty("voices"):
                if wanted in (str(voice.id).lower(), str(voice.name).lower()):
                    for language in voice.languages or []:
                        if isinstance(language, bytes):
                            language = language.decode("utf-8", "ignore").lstrip("\x05")
                        code = str(language).replace("_", "-").lower()
                        found += [code, code.split("-", 1)[0]]
        return found

    def _configure(self, check: bool = False) -> None:
        cfg = self.config
        engine = self.engine
        if cfg.voice:
            if check:  # pyttsx3 queues setProperty, so its own errors would come too late
                _check_voice(engine, cfg.voice)
            engine.setProperty("voice", cfg.voice)
        engine.setProperty("rate", cfg.rate)
        engine.setProperty("volume", cfg.volume)

    def _speak(self, text: str) -> tuple[np.ndarray, int]:
        """int16 samples of `text` and their rate, through save_to_file (call under LOCK)."""
        handle, path = tempfile.mkstemp(suffix=".wav", prefix="mimika-pyttsx3-")
        os.close(handle)
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # the espeak driver prints "Audio saved to"
                self.engine.save_to_file(text, path)
                self.engine.runAndWait()
            try:
                with wave.open(path, "rb") as wav:
                    if wav.getsampwidth() != 2:
                        raise StageError(f"pyttsx3 wrote {8 * wav.getsampwidth()}-bit audio; 16-bit expected")
                    rate, channels = wav.getframerate(), wav.getnchannels()
                    pcm = np.frombuffer(wav.readframes(wav.getnframes()), dtype="<i2")
            except (wave.Error, EOFError) as exc:
                raise StageError(f"pyttsx3 wrote no usable WAV for {text[:40]!r}: {exc}") from None
            if channels > 1:
                pcm = pcm.reshape(-1, channels)[:, 0]
            return pcm.copy(), rate
        finally:
            with contextlib.suppress(OSError):
                os.unlink(path)

    def _speak_piece(self, piece: str, tries: int = 3) -> tuple[np.ndarray, int]:
        """Audio of a piece that has words. pyttsx3's espeak driver (espeak's own thread, in
        retrieval mode) was seen once to hand back an empty file; such a result is retried."""
        for attempt in range(tries):
            with LOCK:
                self._configure()
                speech, got = self._speak(piece)
            if len(speech) >= 0.02 * got:
                return speech, got
            log.warning("pyttsx3 returned no audio for %r (try %d of %d)", piece[:40], attempt + 1, tries)
        raise StageError(f"pyttsx3 returned no audio for {piece[:40]!r}, {tries} times")

    # synthesis ------------------------------------------------------------------------------
    def synthesize(self, text: MarkedText | str) -> Iterator[AudioChunk | Event]:
        cfg = self.config
        marked = speakable_text(text, cfg.max_chars)
        return self._stream(marked)

    def _stream(self, text: MarkedText) -> Iterator[AudioChunk | Event]:
        def speak(start: int, end: int, offset: int) -> SpokenPiece:
            piece = text.text[start:end]
            speech, got = self._speak_piece(piece)
            if got != self.sample_rate:
                raise StageError(f"pyttsx3 changed sample rate from {self.sample_rate} to {got} Hz")
            events, words = self._estimate(text, start, piece, speech, offset)
            return speech.astype(np.float32) * np.float32(1.0 / 32768.0), events, words

        return stream_pieces(text, speak, self.sample_rate, self.alphabet)

    def _estimate(
        self, text: MarkedText, start: int, piece: str, audio: np.ndarray, offset: int
    ) -> tuple[list[Event], list[tuple[int, Word]]]:
        """Estimated phonemes and words of one piece; words also with their plain-text start."""
        if self.config.timing == "aligned":
            return self._aligned(text, start, piece, audio, offset)
        found = list(WORD_PATTERN.finditer(piece))
        phonemes = self._phonemes(piece, [m.group(0) for m in found])
        breaks = {
            i for i, m in enumerate(found[:-1]) if _CLAUSE_PUNCT.search(piece[m.end() : found[i + 1].start()])
        }
        samples = audio.astype(np.float32) / 32768.0
        if not self.clause_pauses:
            breaks = set()
        segments, spans = align(samples, self.sample_rate, phonemes, breaks, self.durations, self.snap)
        events: list[Event] = [self._phoneme(offset + s.start, offset + s.end, s.symbol) for s in segments]
        rate = self.sample_rate
        words: list[tuple[int, Word]] = []
        for match, (a, b) in zip(found, spans, strict=True):
            first, last = start + match.start(), start + match.end() - 1
            source_start, source_end = text.source_position(first), text.source_position(last) + 1
            word = Word((offset + a) / rate, (offset + b) / rate, match.group(0), source_start, source_end)
            words.append((first, word))
            events.append(word)
        return events, words

    def _aligned(
        self, text: MarkedText, start: int, piece: str, audio: np.ndarray, offset: int
    ) -> tuple[list[Event], list[tuple[int, Word]]]:
        """The piece's phonemes and words by espeak + DTW against the engine's own audio."""
        assert self.aligner is not None  # built where timing is "aligned"
        samples = audio.astype(np.float32) / 32768.0
        span = (start, start + len(piece))
        return aligned_piece(
            self.aligner, self.phoneme_voice, self.alphabet, text, span, samples, self.sample_rate, offset
        )

    def _phoneme(self, start: int, end: int, symbol: str) -> Phoneme:
        return Phoneme(start / self.sample_rate, end / self.sample_rate, symbol or "_", self.alphabet)

    def _phonemes(self, piece: str, words: list[str]) -> list[list[str]]:
        """Each word's phonemes; the piece is phonemized whole so that context shapes them."""
        ipa, voice = self.alphabet == "ipa", self.phoneme_voice

        def phonemes(text: str) -> list[str]:
            return self.phonemizer.phonemes(text, voice, ipa)

        groups = [g for clause in phonemes(piece) for g in clause.split()]
        matched = match_word_groups(groups, words, lambda word: " ".join(phonemes(word)).split())
        if matched is None:
            return [_split(" ".join(phonemes(w))) for w in words]
        return [_split(" ".join(groups[i] for i in indices)) for indices in matched]

    def close(self) -> None:
        """The pyttsx3 engine is shared by the process and stays for the next stage."""


def _split(group: str) -> list[str]:
    return [p for p in re.split(r"[|\s]+", group) if p and not is_pause(p)]


_ENGINES: dict[str | None, Any] = {}


@atexit.register
def _release_engines() -> None:
    """Drop the engines while the interpreter is whole: pyttsx3's own __del__ fails at teardown."""
    _ENGINES.clear()


def _engine(driver: str | None) -> Any:
    if driver not in _ENGINES:
        try:
            import pyttsx3
        except ImportError:
            raise ConfigError(
                "the pyttsx3 synthesizer needs pyttsx3: pip install 'mimika[pyttsx3]'"
            ) from None
        try:
            _ENGINES[driver] = pyttsx3.init(driver) if driver else pyttsx3.init()
        except Exception as exc:  # pyttsx3 drivers fail in many ways; all mean "no engine here"
            hint = (
                " (on Linux install the system package libespeak-ng1)" if driver in (None, "espeak") else ""
            )
            raise ConfigError(f"pyttsx3 driver {driver or 'default'} cannot start: {exc}{hint}") from None
    return _ENGINES[driver]


def _check_voice(engine: Any, wanted: str) -> None:
    """Refuse a voice the engine does not list (by id, name or language), naming close ones."""
    names: list[str] = []
    with contextlib.suppress(Exception):
        for voice in engine.getProperty("voices"):
            names.extend([voice.id, voice.name, *(str(lang) for lang in (voice.languages or []))])
    lowered = {n.lower() for n in names if n}
    if not lowered or wanted.lower() in lowered or wanted.split("+", 1)[0].lower() in lowered:
        return
    close = difflib.get_close_matches(wanted.lower(), sorted(lowered), n=5, cutoff=0.5)
    hint = f"; close matches: {', '.join(close)}" if close else ""
    raise ConfigError(f"pyttsx3 has no voice '{wanted}'{hint}")
