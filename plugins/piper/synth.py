"""The Piper synthesizer: a natural neural voice whose phoneme times are the model's own.

Piper's VITS model decides how many frames each phoneme id lasts before it makes a
sample, so those durations (marked as a graph output, see voice.py) place every
phoneme on the audio exactly: timing is "exact", as espeak's. The text is spoken a
piece at a time (a sentence, cut where a break or a <prosody rate> stands), so the
first sentence sounds while the rest waits and an interrupt ends it between
sentences. Piper's phonemes are espeak-ng's IPA (its own copy of espeak-ng), mapped
through the same viseme tables. Emotions and marks become events at the word that
follows them; breaks are silence. A voice file with no duration node falls back to
timing "aligned": the registry's aligner finds its phonemes in its audio.
"""

from __future__ import annotations

import difflib
import logging
import re
import threading
import unicodedata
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
    visemes,
)

from .timing import Unit, centred_alignment, group_spans, is_letter, phoneme_units, renumber_groups
from .voice import find_voice, load_voice

log = logging.getLogger(__name__)

PHONEMIZE_LOCK = threading.Lock()
"""Piper's espeak-ng bridge keeps its voice in global C state, and a synthesis phonemizes as it
goes: one synthesis at a time per process."""

RATE_WORDS = {"x-slow": 0.5, "slow": 0.75, "medium": 1.0, "fast": 1.35, "x-fast": 1.75}
"""<prosody rate=...> keywords as speed factors (SSML leaves the numbers to the engine)."""
_RATE_NUMBER = re.compile(r"\s*([+-]?)(\d+(?:\.\d+)?)\s*(%?)\s*")
_NOT_IN_A_WORD = re.compile(r"[^\w\u02b0-\u02ff\u0300-\u036f]+")
_NO_STRESS = str.maketrans("", "", "ˈˌ")


class PiperSynthesizer(Synthesizer["PiperSynthesizer.Config"]):
    """A Piper voice on onnxruntime; phoneme times from the model's durations (see module doc)."""

    emits = frozenset({"phoneme", "word", "sentence", "mark", "emotion"})
    timing: Timing = "exact"

    class Config(StageConfig):
        voice: str = "en_US-joe-medium"
        """An installed voice (a voice package's name, or its model's, as `en_US-joe-medium`) or
        the path of an .onnx voice with its .onnx.json beside it. A voice whose model has no
        duration node is timed by alignment instead (timing: aligned, the align extra)."""
        rate: float = Field(1.0, ge=0.25, le=4.0)
        """Speed: 2 speaks twice as fast (the voice's length_scale is divided by it)."""
        length_scale: float | None = Field(None, gt=0, le=10)
        """Phoneme length (default: the voice's own, usually 1); rate divides it."""
        noise_scale: float | None = Field(None, ge=0, le=2)
        """Generator noise (default: the voice's own, usually 0.667)."""
        noise_w_scale: float | None = Field(None, ge=0, le=2)
        """Phoneme width noise (default: the voice's own, usually 0.8)."""
        speaker: int | None = Field(None, ge=0)
        """Speaker id of a voice with several speakers (default: its first)."""
        max_chars: int = Field(500_000, ge=1)
        """Longer texts are refused with an error rather than synthesized for hours."""

    def __init__(
        self, config: PiperSynthesizer.Config | None = None, context: BuildContext | None = None
    ) -> None:
        super().__init__(config, context)
        cfg = self.config
        files = find_voice(cfg.voice, self.context.resolve)
        self.voice, exact = load_voice(files)
        voice_config = self.voice.config
        if cfg.speaker is not None and cfg.speaker >= max(1, voice_config.num_speakers):
            raise ConfigError(
                f"synthesizer.speaker: {cfg.speaker} is not a speaker of {files.model.name} "
                f"(it has {voice_config.num_speakers})"
            )
        self.sample_rate = int(voice_config.sample_rate)
        self.alphabet = "ipa"
        self.language = str(voice_config.espeak_voice)
        self.digraphs = frozenset(k for k in visemes.phoneme_table("ipa") if len(k) > 1)
        self.aligner: Any = None
        if not exact:
            self.timing = "aligned"
            self.aligner = self.context.capability("aligner", "espeak-dtw")
            log.warning("piper voice %s gives no phoneme durations: its timing is aligned", files.model.name)

    def synthesize(self, text: MarkedText | str) -> Iterator[AudioChunk | Event]:
        """Check the text now (errors raise here), then speak it piece by piece as it is read."""
        marked = speakable_text(text, self.config.max_chars)

        def speak(start: int, end: int, offset: int) -> SpokenPiece:
            return self._speak(marked, start, end, offset)

        return stream_pieces(marked, speak, self.sample_rate, self.alphabet, rate_spans=True)

    # ------------------------------------------------------------------------------------
    def _speak(self, text: MarkedText, start: int, end: int, offset: int) -> SpokenPiece:
        from piper.config import SynthesisConfig

        cfg = self.config
        base = cfg.length_scale if cfg.length_scale is not None else self.voice.config.length_scale
        syn = SynthesisConfig(
            speaker_id=cfg.speaker,
            length_scale=base / (cfg.rate * prosody_rate(text, start)),
            noise_scale=cfg.noise_scale,
            noise_w_scale=cfg.noise_w_scale,
        )
        piece = text.text[start:end]
        try:
            with PHONEMIZE_LOCK:
                sentences = list(self.voice.synthesize(piece, syn, include_alignments=True))
        except Exception as exc:  # onnxruntime and the bridge fail in many ways; all end this text
            raise StageError(f"piper synthesis failed: {type(exc).__name__}: {exc}") from None
        audio = np.concatenate([s.audio_float_array for s in sentences] or [np.zeros(0, np.float32)])
        if self.aligner is not None or any(s.phoneme_alignments is None for s in sentences):
            if self.aligner is None:
                self.aligner = self.context.capability("aligner", "espeak-dtw")
            found, words = aligned_piece(
                self.aligner, self.language, "espeak", text, (start, end), audio, self.sample_rate, offset
            )
            return audio, found, words  # the aligner's phonemes are espeak's mnemonics
        units: list[Unit] = []
        at, groups = offset, 0
        for sentence in sentences:
            alignment = centred_alignment(
                [(a.phoneme, len(a.phoneme_ids)) for a in sentence.phoneme_alignments],
                sentence.phoneme_id_samples,
            )
            spoken = phoneme_units(alignment, at, self.digraphs)
            groups = renumber_groups(spoken, groups)
            units += spoken
            at += len(sentence.audio_float_array)
            if spoken:
                spoken[-1].end = at  # the model's lengths sum to the audio's; this keeps tiling if not
        rate = self.sample_rate
        events: list[Event] = [Phoneme(u.start / rate, u.end / rate, u.symbol, self.alphabet) for u in units]
        words = self._words(text, start, piece, units)
        events += [word for _, word in words]
        return audio, events, words

    def _words(self, text: MarkedText, start: int, piece: str, units: list[Unit]) -> list[tuple[int, Word]]:
        """Every word of the piece with its time: the phoneme groups it spoke (see
        match_word_groups); where espeak ran words together ("in the" is one group) or split
        one, each word's own phonemes are found in the piece's (`spoken_spans`)."""
        spans = group_spans(units)
        found = list(WORD_PATTERN.finditer(piece))
        order = sorted(spans)
        said = [m.group(0) for m in found]
        matched = match_word_groups([spans[g][2] for g in order], said, self._word_groups)
        times: list[tuple[int, int]]
        if matched is not None and all(matched):
            times = [(spans[order[idx[0]]][0], spans[order[idx[-1]]][1]) for idx in matched]
        else:
            speech = [u for u in units if u.group >= 0] or units
            alone = ["".join(self._word_groups(w)).translate(_NO_STRESS) for w in said]
            times = spoken_spans(speech, alone)
        rate = self.sample_rate
        words: list[tuple[int, Word]] = []
        for match, (a, b) in zip(found, times, strict=True):
            plain_first, plain_last = start + match.start(), start + match.end() - 1
            source = (text.source_position(plain_first), text.source_position(plain_last) + 1)
            words.append((plain_first, Word(a / rate, b / rate, match.group(0), *source)))
        return words

    def _word_groups(self, word: str) -> list[str]:
        """The phoneme words Piper reads `word` as, alone ("42": two)."""
        with PHONEMIZE_LOCK:
            sentences = self.voice.phonemize(word)
        spoken = " ".join(unicodedata.normalize("NFC", "".join(s)) for s in sentences)
        return [g for g in _NOT_IN_A_WORD.split(spoken) if g and is_letter(g)]

    def close(self) -> None:
        """The voice's session is freed with the stage."""
        self.voice = None


def spoken_spans(speech: list[Unit], alone: list[str]) -> list[tuple[int, int]]:
    """(first, end sample) of each word in `speech` (its phoneme units), found by matching the
    words' phonemes said alone (`alone`, joined) with the units' symbols; a word whose
    phonemes are not there at all gets no time of its own, at the end of the one before."""
    spoken = "".join(u.symbol for u in speech)
    owner = [k for k, u in enumerate(speech) for _ in u.symbol]
    wanted = "".join(alone)
    where = np.full(len(wanted) + 1, -1)
    for tag, i1, i2, j1, j2 in difflib.SequenceMatcher(None, wanted, spoken, autojunk=False).get_opcodes():
        if tag in ("equal", "replace") and j2 > j1:
            where[i1:i2] = np.minimum(j1 + np.arange(i2 - i1) * (j2 - j1) // max(1, i2 - i1), j2 - 1)
    times: list[tuple[int, int]] = []
    at, cursor = speech[0].start, 0
    for phonemes in alone:
        hits = [int(j) for j in where[cursor : cursor + len(phonemes)] if j >= 0]
        cursor += len(phonemes)
        if hits:
            first, last = speech[owner[hits[0]]], speech[owner[hits[-1]]]
            begin = max(at, first.start)
            times.append((begin, max(begin, last.end)))
            at = times[-1][1]
        else:
            times.append((at, at))
    return times


def prosody_rate(text: MarkedText, position: int) -> float:
    """The speed factor of the <prosody rate> spans around `position` (nested ones multiply)."""
    factor = 1.0
    for span in text.spans:
        if span.tag != "prosody" or not (span.start <= position < span.end):
            continue
        value = dict(span.attributes).get("rate")
        if value is not None:
            factor *= rate_factor(value)
    return factor


def rate_factor(value: str) -> float:
    """An SSML rate (x-slow .. x-fast, 150%, +20%, -10%, 1.5) as a speed factor; 1 if unreadable."""
    key = value.strip().lower()
    if key in RATE_WORDS:
        return RATE_WORDS[key]
    match = _RATE_NUMBER.fullmatch(key)
    if not match:
        log.warning("piper ignores <prosody rate=%r>: not x-slow .. x-fast, a percentage or a number", value)
        return 1.0
    sign, number, percent = match.groups()
    amount = float(number) / (100.0 if percent else 1.0)
    factor = 1.0 + amount if sign == "+" else 1.0 - amount if sign == "-" else amount
    return min(4.0, max(0.25, factor))
