"""One recording, with or without its text, to timed events: the method chosen by language.

- text, English: PocketSphinx forced alignment (phones in ARPAbet);
- text, any espeak voice (and English with method "espeak"): espeak + DTW;
- no text, English: the registry's recognizer (Whisper, where the whisper extra is
  installed) hears the words, which are then aligned as a given text would be, so the
  phonemes are the words' own; without one, or for another language, PocketSphinx's
  phone decoder (English phones: for another language an approximation, and the result
  says so).
Every path with text is scored by `espeak_dtw.match_score`, and refused below
`MIN_CONFIDENCE` (see tools/bench_align.py for where that threshold comes from).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from mimika.pipeline.api import (
    BuildContext,
    ConfigError,
    Emotion,
    EmotionMarker,
    Event,
    Mark,
    MarkedText,
    NamedMark,
    Phoneme,
    Phonemizer,
    PluginError,
    Recognizer,
    Word,
)

from . import espeak_dtw, features, sphinx
from .decode import resample

MIN_CONFIDENCE = 0.095
"""Refuse below this. tools/bench_align.py: on the human clips a matching text scores
0.116-0.128 and other sentences' texts at most 0.074, so the threshold is the middle of that
gap; on espeak speech matching texts score >= 0.199 and some other sentences' texts reach
0.109 (they share words and sounds), so a few of those pass: the threshold catches a text
that plainly does not match, not one that differs by a phrase."""
METHODS = ("auto", "espeak", "sphinx")


@dataclass(frozen=True)
class Result:
    events: tuple[Event, ...]
    timing: str
    """"aligned" (with text) or "recognized" (without)."""
    method: str
    confidence: float | None
    note: str = ""
    words: str = ""
    """The words recognized, where there was no text."""


def is_english(language: str) -> bool:
    return language.lower().split("+")[0].split("-")[0] == "en"


def align(
    samples: np.ndarray,
    rate: int,
    text: MarkedText | None,
    language: str = "en-us",
    method: str = "auto",
    min_confidence: float = MIN_CONFIDENCE,
) -> Result:
    """Events on `samples`' timeline. ConfigError when the text plainly does not match (scores
    below `min_confidence`)."""
    audio = resample(samples, rate, features.RATE)
    if text is None:
        return recognize(audio, language)
    use_sphinx = method == "sphinx" or (method == "auto" and is_english(language))
    if method == "sphinx" and not is_english(language):
        raise ConfigError(f"--method sphinx: PocketSphinx has an English model only, not '{language}'")
    voice = "en-us" if language.lower() == "en" else language
    result = align_sphinx(audio, text, voice) if use_sphinx else None
    if result is None or (result.confidence is None and method == "auto"):
        # PocketSphinx finds no path through a long recording in one piece (a 2-minute one
        # fails), nor through a wrong text: espeak+DTW's confidence then decides
        found = espeak_dtw.align_espeak(audio, features.RATE, text, voice)
        note = "PocketSphinx found no alignment; espeak+DTW used" if result is not None else ""
        result = Result(found.events, "aligned", found.method, found.confidence, note)
    if result.confidence is None or result.confidence < min_confidence:
        shown = "none" if result.confidence is None else f"{result.confidence:.2f}"
        raise ConfigError(
            f"--text does not match the recording (alignment confidence {shown}, "
            f"below {MIN_CONFIDENCE:.3f}); check that the text is what is said"
        )
    return result


def align_sphinx(audio: np.ndarray, text: MarkedText, voice: str) -> Result:
    spans = sphinx.words_of(text.text)
    tokens = [text.text[a:b] for a, b in spans]
    found = sphinx.force_align(audio, tokens, lambda w: espeak_phonemes(w, voice))
    if found is None:
        return Result((), "aligned", "pocketsphinx", None)
    # the score only decides refusal here: the second sex is spoken only when the first fails
    score = espeak_dtw.choose_reference(audio, *features.analyze(audio), text, voice, MIN_CONFIDENCE).score
    return Result(
        sphinx_events(found, text, spans, len(audio) / features.RATE), "aligned", "pocketsphinx", score
    )


def sphinx_events(
    found: sphinx.SphinxResult, text: MarkedText, spans: list[tuple[int, int]], end: float
) -> tuple[Event, ...]:
    """Phonemes tiling the audio, words with their places in the source, markers on words.
    A given word PocketSphinx was not given (it has no pronunciation) is still a word: it
    takes no time, where the next one starts, with confidence 0."""
    events: list[Event] = []
    cursor = 0.0
    timed: dict[int, tuple[float, float]] = {}
    aligned = iter(found.spoken or range(len(spans)))
    for word, phones in found.words:
        for phone in phones:
            start, stop = min(phone.start, end), min(phone.end, end)  # the last edge may pass the end
            if start > cursor:
                events.append(Phoneme(cursor, start, "SIL", "arpabet"))
            events.append(Phoneme(start, max(stop, start), phone.label, "arpabet"))
            cursor = max(cursor, stop)
        name = word.label.split("(")[0]
        if name.startswith("<") or name.startswith("[") or name == "(NULL)":
            continue
        index = next(aligned, None)
        if index is not None:
            timed[index] = (min(word.start, end), min(word.end, end))
    if end > cursor:
        events.append(Phoneme(cursor, end, "SIL", "arpabet"))
    words: list[Word] = []
    later = end
    for index in reversed(range(len(spans))):  # backwards: an unplaced word waits for the next
        a, b = spans[index]
        start, stop = timed.get(index, (later, later))
        words.append(
            Word(
                start,
                stop,
                text.text[a:b],
                text.source_position(a),
                text.source_position(b - 1) + 1,
                confidence=None if index in timed else 0.0,
            )
        )
        later = start
    words.reverse()
    events += words
    events += markers_on_words(text, list(zip(spans, words, strict=True)), end)
    return tuple(sorted(events, key=lambda e: e.start))


def markers_on_words(text: MarkedText, placed: list[tuple[tuple[int, int], Word]], end: float) -> list[Event]:
    """Each emotion marker and named mark starts with the first word at or after it."""
    out: list[Event] = []
    for marker in text.markers:
        time = next((w.start for (a, _), w in placed if a >= marker.position), end)
        if isinstance(marker, EmotionMarker):
            out.append(Emotion(time, marker.name, marker.intensity))
        elif isinstance(marker, NamedMark):
            out.append(Mark(time, marker.name))
    return out


def recognize(audio: np.ndarray, language: str) -> Result:
    """No text: the words recognized and aligned where a recognizer hears this language, else phones."""
    words = recognized_words(audio) if is_english(language) else ""
    if words:
        try:
            # the recognizer's words are its best guess, not a user's claim: any score is kept
            found = align(audio, features.RATE, MarkedText.plain(words), language, min_confidence=0.0)
        except ConfigError:  # no alignment at all: phones then
            pass
        else:
            return Result(
                found.events, "recognized", f"whisper + {found.method}", found.confidence, words=words
            )
    return recognize_phones(audio, language)


def recognized_words(audio: np.ndarray) -> str:
    """What the registry's `whisper` recognizer hears in 16 kHz `audio` ("" where none is installed)."""
    try:
        recognizer = _recognizer()
    except (ConfigError, PluginError):
        return ""
    return recognizer(audio.astype(np.float32), features.RATE).strip()


@functools.lru_cache(maxsize=1)
def _recognizer() -> Recognizer:
    return BuildContext().capability("recognizer", "whisper")()


def recognize_phones(audio: np.ndarray, language: str) -> Result:
    found = sphinx.recognize_phones(audio)
    events = [Phoneme(p.start, p.end, p.label, "arpabet") for _, phones in found.words for p in phones]
    note = (
        ""
        if is_english(language)
        else f"phones of '{language}' recognized with the English model (an approximation)"
    )
    return Result(tuple(events), "recognized", "pocketsphinx-phones", None, note)


def espeak_phonemes(word: str, voice: str) -> list[str]:
    """espeak's phoneme mnemonics for one word (a number is read out, as espeak says it)."""
    clauses = _phonemizer().phonemes(word, voice)
    return [p for clause in clauses for w in clause.split() for p in w.split("|") if p]


@functools.lru_cache(maxsize=1)
def _phonemizer() -> Phonemizer:
    """The espeak plugin's phonemizer, asked of the registry once per process."""
    return BuildContext().capability("phonemizer", "espeak")()
