"""Estimate phoneme times for audio that came without them (pyttsx3 gives none).

The phonemes are known (espeak-ng's text-to-phonemes); where they fall is not.
Three steps, each using what the audio plainly shows:
1. speech and silence from the short-time energy: the leading and trailing
   silence, and the pauses between clauses (a comma or a full stop makes one);
2. each clause's phonemes are spread over its stretch of speech in proportion to
   typical phoneme durations by class (vowels long, stressed and long vowels
   longer, reduced ones short, stops short), the clause's last syllable
   stretched as speech slows into a pause;
3. each consonant-vowel boundary moves to the steepest energy rise or fall near
   it, since a vowel is the loudest part of a syllable.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

HOP_SECONDS = 0.005
MIN_PAUSE_SECONDS = 0.09
SILENCE_BELOW_PEAK_DB = 38.0

_ESPEAK_VOWEL_CHARS = set("aeiouAEIOUV@03&yY")
_IPA_VOWEL_CHARS = set("aeiouyɑɐɒæɛɜɝəɚɪɨʉʊʌɔøœɤɯɵɘɞʏɶ")
_STOPS = {
    "p",
    "b",
    "t",
    "d",
    "k",
    "g",
    "t2",
    "d2",
    "tS",
    "dZ",
    "ts",
    "dz",
    "ʔ",
    "c",
    "ɟ",
    "q",
    "ɡ",
    "tʃ",
    "dʒ",
}
_FRICATIVES = set("fvTDszSZxhçʝθðʃʒɸβɣχʁħʕɦ")
_NASALS = set("mnNɲŋɱ")


@dataclass(frozen=True)
class Segment:
    start: int
    """Sample index in the audio given to `align`."""
    end: int
    symbol: str


def is_pause(symbol: str) -> bool:
    return not symbol or symbol.startswith("_")


def is_vowel(symbol: str) -> bool:
    core = symbol.lstrip("'ˈˌ,%=")
    if not core:
        return False
    return core[0] in _ESPEAK_VOWEL_CHARS or core[0] in _IPA_VOWEL_CHARS


def typical_duration(symbol: str) -> float:
    """Seconds a phoneme usually lasts at about 175 words per minute (only ratios matter)."""
    stressed = symbol[:1] in ("'", "ˈ")
    core = symbol.lstrip("'ˈˌ,%=")
    if is_vowel(symbol):
        long = (
            ":" in core or "ː" in core or sum(c in _ESPEAK_VOWEL_CHARS | _IPA_VOWEL_CHARS for c in core) > 1
        )
        reduced = core in ("@", "ə", "I", "ɪ", "I2", "i", "U", "ʊ", "a#", "@2", "@5")
        base = 0.13 if long else 0.055 if reduced else 0.085
        return base * (1.3 if stressed else 1.0)
    base_char = core.rstrip("2#:;ʲ̪ʰ")
    if core in _STOPS or base_char in _STOPS:
        return 0.075
    if core[:1] in _FRICATIVES:
        return 0.06 if core[:1] in "hɦ" else 0.09
    if core[:1] in _NASALS:
        return 0.065
    return 0.055  # liquids, glides, taps and the rest


@dataclass(frozen=True)
class DurationModel:
    """Typical duration per phoneme symbol, and how much a clause's last syllable stretches."""

    table: dict[str, float] = field(default_factory=dict)
    """Per-symbol durations in seconds that override the class-based ones."""
    pre_pause_vowel: float = 1.6
    pre_pause_consonant: float = 1.2

    def duration(self, symbol: str) -> float:
        found = self.table.get(symbol)
        if found is None:
            core = symbol.lstrip("'ˈˌ,%=")
            found = next((self.table[k] for k in (core, "'" + core, "ˈ" + core) if k in self.table), None)
        return found if found is not None else typical_duration(symbol)


DEFAULT_MODEL = DurationModel()


def energy_db(audio: np.ndarray, sample_rate: int) -> tuple[np.ndarray, int]:
    """Short-time RMS level in dB per 5 ms hop (10 ms window), and the hop in samples."""
    hop = max(1, round(sample_rate * HOP_SECONDS))
    count = max(1, len(audio) // hop)
    padded = np.zeros((count + 1) * hop, dtype=np.float64)
    padded[: min(len(audio), len(padded))] = audio[: len(padded)]
    frames = padded[: count * hop].reshape(count, hop)
    power = (frames**2).mean(axis=1)
    power = 0.5 * (power + np.append(power[1:], power[-1]))  # 2-hop window
    return 10.0 * np.log10(power + 1e-12), hop


def speech_mask(level: np.ndarray) -> np.ndarray:
    threshold = max(level.max() - SILENCE_BELOW_PEAK_DB, -70.0)
    return level > threshold


def silent_runs(mask: np.ndarray, min_frames: int) -> list[tuple[int, int]]:
    """(first, end) frame ranges of silence at least `min_frames` long, inside the speech."""
    voiced = np.flatnonzero(mask)
    if len(voiced) == 0:
        return []
    runs, start = [], None
    for i in range(voiced[0], voiced[-1] + 1):
        if not mask[i] and start is None:
            start = i
        elif mask[i] and start is not None:
            if i - start >= min_frames:
                runs.append((start, i))
            start = None
    return runs


def align(
    audio: np.ndarray,
    sample_rate: int,
    words: list[list[str]],
    breaks_after: set[int],
    model: DurationModel = DEFAULT_MODEL,
    snap: bool = True,
) -> tuple[list[Segment], list[tuple[int, int]]]:
    """Phoneme segments tiling the audio ("_" for silence), and each word's (start, end) sample.

    `words` holds each word's phonemes; `breaks_after` the indices of words that
    end a clause (a pause may follow them).
    """
    total = len(audio)
    level, hop = energy_db(audio, sample_rate)
    mask = speech_mask(level)
    voiced = np.flatnonzero(mask)
    flat = [(w, p) for w, phonemes in enumerate(words) for p in phonemes]
    if len(voiced) == 0 or not flat:
        return [Segment(0, total, "_")] if total else [], [(0, 0) for _ in words]
    speech_start, speech_end = int(voiced[0]) * hop, min(total, (int(voiced[-1]) + 1) * hop)

    groups = _clauses(len(words), breaks_after)
    pauses = [(a * hop, b * hop) for a, b in silent_runs(mask, round(MIN_PAUSE_SECONDS / HOP_SECONDS))]
    regions = _regions(words, groups, pauses, speech_start, speech_end, model)

    segments: list[Segment] = []
    word_spans: list[list[int]] = [[-1, -1] for _ in words]
    cursor = 0
    for first_word, last_word, start, end in regions:
        if start > cursor:
            segments.append(Segment(cursor, start, "_"))
        items = [(w, p) for w in range(first_word, last_word + 1) for p in words[w]]
        if not items:  # words with no known phonemes: the stretch stays unlabelled, as silence
            segments.append(Segment(start, end, "_"))
            for w in range(first_word, last_word + 1):
                word_spans[w] = [start, end]
            cursor = end
            continue
        symbols = [p for _, p in items]
        bounds = _spread(_durations(symbols, breaks_after, [w for w, _ in items], model), start, end)
        if snap:
            bounds = _snap(bounds, [p for _, p in items], level, hop)
        for (w, symbol), a, b in zip(items, bounds[:-1], bounds[1:], strict=True):
            if b > a:
                segments.append(Segment(a, b, symbol))
            span = word_spans[w]
            span[0] = a if span[0] < 0 else span[0]
            span[1] = b
        cursor = end
    if total > cursor:
        segments.append(Segment(cursor, total, "_"))
    spans: list[tuple[int, int]] = []
    for s, e in word_spans:  # a word without phonemes sits where the one before it ended
        previous = spans[-1][1] if spans else 0
        spans.append((s, e) if s >= 0 else (previous, previous))
    return segments, spans


def _durations(
    symbols: list[str], breaks_after: set[int], word_of: list[int], model: DurationModel
) -> list[float]:
    """Typical durations, with the clause's last syllable lengthened as speech slows into a pause."""
    durations = [model.duration(p) for p in symbols]
    ends_clause = [
        i
        for i in range(len(symbols))
        if i == len(symbols) - 1 or (word_of[i] in breaks_after and word_of[i + 1] != word_of[i])
    ]
    for last in ends_clause:
        i = last
        while i >= 0 and word_of[i] == word_of[last] and not is_vowel(symbols[i]):
            durations[i] *= model.pre_pause_consonant
            i -= 1
        if i >= 0 and word_of[i] == word_of[last]:
            durations[i] *= model.pre_pause_vowel
    return durations


def _clauses(count: int, breaks_after: set[int]) -> list[tuple[int, int]]:
    groups, first = [], 0
    for w in range(count):
        if w in breaks_after or w == count - 1:
            groups.append((first, w))
            first = w + 1
    return groups


def _regions(
    words: list[list[str]],
    groups: list[tuple[int, int]],
    pauses: list[tuple[int, int]],
    speech_start: int,
    speech_end: int,
    model: DurationModel,
) -> list[tuple[int, int, int, int]]:
    """(first word, last word, start, end sample) of each stretch of speech between pauses."""
    weights = [sum(model.duration(p) for w in range(a, b + 1) for p in words[w]) for a, b in groups]
    total_weight = sum(weights) or 1.0
    span = speech_end - speech_start
    expected = []  # where each clause break is expected, in samples
    acc = 0.0
    for weight in weights[:-1]:
        acc += weight
        expected.append(speech_start + span * acc / total_weight)
    chosen: dict[int, tuple[int, int]] = {}
    available = sorted(pauses, key=lambda p: p[0])
    if len(available) > len(expected):  # keep the longest: short gaps are stop closures
        available = sorted(sorted(available, key=lambda p: p[0] - p[1])[: len(expected)], key=lambda p: p[0])
    last_break = -1
    for pause in available:
        middle = (pause[0] + pause[1]) / 2
        candidates = [i for i in range(last_break + 1, len(expected)) if i not in chosen]
        if not candidates:
            break
        best = min(candidates, key=lambda i: abs(expected[i] - middle))
        chosen[best] = pause
        last_break = best
    regions: list[tuple[int, int, int, int]] = []
    start, first_word = speech_start, groups[0][0]
    for i, (_, last_word) in enumerate(groups):
        if i < len(expected) and i in chosen:
            regions.append((first_word, last_word, start, chosen[i][0]))
            start, first_word = chosen[i][1], last_word + 1
        elif i == len(groups) - 1:
            regions.append((first_word, last_word, start, speech_end))
        # else: no pause found after this clause, so it runs on into the next one
    return regions


def _spread(durations: list[float], start: int, end: int) -> list[int]:
    weights = np.asarray(durations, dtype=np.float64)
    cumulative = np.concatenate([[0.0], np.cumsum(weights)])
    cumulative /= cumulative[-1] if cumulative[-1] > 0 else 1.0
    return [round(start + (end - start) * float(c)) for c in cumulative]


def _snap(bounds: list[int], symbols: list[str], level: np.ndarray, hop: int) -> list[int]:
    """Move consonant/vowel boundaries to the steepest energy change in the right direction nearby."""
    if len(level) < 3:
        return bounds
    smooth = np.convolve(level, np.ones(3) / 3.0, mode="same")
    slope = np.gradient(smooth)
    out = list(bounds)
    for i in range(1, len(bounds) - 1):
        before, after = symbols[i - 1], symbols[i]
        rising = not is_vowel(before) and is_vowel(after)
        falling = is_vowel(before) and not is_vowel(after)
        if not (rising or falling):
            continue
        reach = max(1, int(0.35 * min(out[i] - out[i - 1], bounds[i + 1] - bounds[i]) / hop))
        centre = bounds[i] // hop
        lo, hi = max(0, centre - reach), min(len(slope) - 1, centre + reach)
        if hi <= lo:
            continue
        window = slope[lo : hi + 1] * (1.0 if rising else -1.0)
        best = lo + int(np.argmax(window))
        if window[best - lo] > 0.5:  # a real change of level, in dB per hop
            candidate = best * hop
            out[i] = min(max(candidate, out[i - 1] + 1), bounds[i + 1] - 1)
    return out
