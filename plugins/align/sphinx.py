"""English through PocketSphinx: forced alignment with its alignment API, and its phone
decoder (the phone loop with the en-us phone language model, as Rhubarb Lip Sync does) when
there is no text. The en-us model ships inside the pocketsphinx wheel.

A word missing from CMUdict gets its pronunciation from espeak's phonemes, mapped to
ARPAbet. Times come in 10 ms frames.
"""

from __future__ import annotations

import re
import threading
from dataclasses import dataclass
from functools import cache

import numpy as np

from mimika.pipeline.api import ConfigError

RATE = 16000
FRAME = 0.01
WINDOW = 0.025625
"""PocketSphinx's analysis window (its -wlen default)."""
EDGE = WINDOW / 2 - FRAME / 2
"""Frame k's window starts at k * FRAME and is centred WINDOW / 2 later, so the instant between
frames k - 1 and k, which PocketSphinx reports as k * FRAME, is this much later (7.8 ms).
Without it, word starts ran early: 8-10 ms on Piper speech and 13-19 ms on espeak speech,
where the truth is exact."""

# espeak's en-us phoneme mnemonics -> ARPAbet, for words CMUdict lacks
ESPEAK_ARPABET = {
    "a": "AE", "a#": "AH", "aa": "AA", "A:": "AA", "A@": "AA R", "@": "AH", "@2": "AH", "@5": "AH",
    "3": "ER", "3:": "ER", "@L": "AH L", "e": "EH", "E": "EH", "e@": "EH R", "i": "IY", "i:": "IY",
    "I": "IH", "I2": "IH", "I#": "IH", "i@": "IH R", "i@3": "IH R", "0": "AA", "O": "AO", "O:": "AO",
    "O@": "AO R", "o@": "AO R", "u": "UW", "u:": "UW", "U": "UH", "U@": "UH R", "V": "AH",
    "aI": "AY", "aI@": "AY ER", "aI3": "AY ER", "aU": "AW", "aU@": "AW ER", "eI": "EY", "OI": "OY",
    "oU": "OW", "p": "P", "b": "B", "m": "M", "f": "F", "v": "V", "w": "W", "T": "TH", "D": "DH",
    "t": "T", "d": "D", "t#": "T", "n": "N", "N": "NG", "l": "L", "r": "R", "s": "S", "z": "Z",
    "S": "SH", "Z": "ZH", "tS": "CH", "dZ": "JH", "j": "Y", "k": "K", "g": "G", "h": "HH",
}  # fmt: skip
_WORD = re.compile(r"[A-Za-z0-9]+(?:['’][A-Za-z0-9]+)*")


@dataclass(frozen=True)
class Segment:
    start: float
    end: float
    label: str


@dataclass(frozen=True)
class SphinxResult:
    words: tuple[tuple[Segment, tuple[Segment, ...]], ...]
    """Each word with its phones (ARPAbet; silences are words '<sil>' with phone 'SIL')."""
    score: float
    """Mean acoustic log-likelihood per frame (PocketSphinx's logmath units)."""
    spoken: tuple[int, ...] = ()
    """For forced alignment, the indexes of the given words that were aligned (a word with no
    pronunciation at all is not; the caller still places it)."""


DITHER = 1e-4
"""Seeded noise at -80 dBFS (3 LSB) added before decoding: PocketSphinx's feature
extraction loses its way on runs of exact digital silence (espeak's pauses), and then finds
no alignment at all (20 of 43 espeak sentences at 180 wpm without it, none with it)."""


def pcm16(samples: np.ndarray) -> bytes:
    noise = np.random.default_rng(0).normal(0.0, DITHER, samples.size)
    return (np.clip(samples + noise, -1.0, 1.0) * 32767).astype("<i2").tobytes()


def words_of(text: str) -> list[tuple[int, int]]:
    """The (start, end) spans of the words PocketSphinx is given."""
    return [m.span() for m in _WORD.finditer(text)]


@cache
def _model() -> tuple[str, str]:
    from pocketsphinx import get_model_path

    return get_model_path("en-us/en-us"), get_model_path("en-us/cmudict-en-us.dict")


LOCK = threading.Lock()
"""One decoder of each kind per process, built once (loading the model takes ~0.2 s), used
by one alignment at a time."""


@cache
def _decoder(kind: str):
    from pocketsphinx import Decoder, get_model_path

    hmm, dictionary = _model()
    options: dict = {"bestpath": False}
    if kind == "align":
        # ds 2 scores the Gaussians on every other frame and reuses them between: alignment 40%
        # faster, word starts on Piper speech the same (p90 40.6 against 40.5 ms); it finds no
        # path more often (5 of 43 espeak sentences, none at ds 1), so those go again at ds 1
        options["ds"] = 2
    if kind == "phones":  # Rhubarb Lip Sync's settings for the phone loop
        options = {"allphone": get_model_path("en-us/en-us-phone.lm.bin"), "lw": 2.0, "pip": 0.1}
        options |= {"beam": 1e-20, "pbeam": 1e-20}
    return Decoder(samprate=RATE, hmm=hmm, dict=dictionary, lm=None, loglevel="FATAL", **options)


def force_align(samples: np.ndarray, words: list[str], pronounce) -> SphinxResult | None:
    """Align `words` (16 kHz `samples`); None when PocketSphinx finds no path through them (the
    text does not match the audio). `pronounce(word)` gives espeak phonemes for an unknown word."""
    with LOCK:
        found = _force_align(_decoder("align"), samples, words, pronounce)
        return (
            found
            if found is not None
            else _force_align(_decoder("align-every-frame"), samples, words, pronounce)
        )


def _force_align(decoder, samples: np.ndarray, words: list[str], pronounce) -> SphinxResult | None:
    spoken: list[str] = []
    indexes: list[int] = []
    for index, word in enumerate(words):
        key = word.lower().replace("’", "'")
        if decoder.lookup_word(key) is None:
            phones = to_arpabet(pronounce(word))
            if not phones:
                continue
            decoder.add_word(key, " ".join(phones), True)
        spoken.append(key)
        indexes.append(index)
    if not spoken:
        return None
    pcm = pcm16(samples)
    try:
        decoder.set_align_text(" ".join(spoken))
        decoder.start_utt()
        decoder.process_raw(pcm, full_utt=True)
        decoder.end_utt()
        decoder.set_alignment()
        decoder.start_utt()
        decoder.process_raw(pcm, full_utt=True)
        decoder.end_utt()
        alignment = decoder.get_alignment()
    except RuntimeError:
        return None
    if alignment is None:
        return None
    out: list[tuple[Segment, tuple[Segment, ...]]] = []
    total = 0.0
    for word in alignment:
        segments = tuple(Segment(_at(p.start), _at(p.start + p.duration), p.name) for p in word)
        total += word.score
        out.append((Segment(_at(word.start), _at(word.start + word.duration), word.name), segments))
    frames = max(1, decoder.n_frames())
    return SphinxResult(tuple(out), total / frames, tuple(indexes))


def recognize_phones(samples: np.ndarray) -> SphinxResult:
    """The phone loop's best phone sequence; noise labels (+NSN+, +SPN+ ...) become silence."""
    with LOCK:
        decoder = _decoder("phones")
        decoder.start_utt()
        decoder.process_raw(pcm16(samples), full_utt=True)
        decoder.end_utt()
        segments = list(decoder.seg())
        frames = max(1, decoder.n_frames())
    phones = []
    total = 0.0
    for seg in segments:
        label = "SIL" if seg.word.startswith("+") or seg.word.startswith("<") else seg.word
        phones.append(Segment(_at(seg.start_frame), _at(seg.end_frame + 1), label))
        total += seg.ascore
    if not phones:
        raise ConfigError("PocketSphinx recognized nothing in the recording")
    return SphinxResult(((Segment(phones[0].start, phones[-1].end, ""), tuple(phones)),), total / frames)


def _at(frame: int) -> float:
    """The time of the edge before `frame` (see EDGE); the first edge stays at 0."""
    return frame * FRAME + EDGE if frame > 0 else 0.0


def to_arpabet(espeak_phonemes: list[str]) -> list[str]:
    """espeak mnemonics (stress marks stripped) as ARPAbet; unknown ones are left out."""
    out: list[str] = []
    for symbol in espeak_phonemes:
        key = symbol.strip("'ˈˌ,%=!")
        mapped = ESPEAK_ARPABET.get(key) or ESPEAK_ARPABET.get(key.rstrip(":;"))
        if mapped:
            out += mapped.split()
    return out
