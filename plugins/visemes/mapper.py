"""The "visemes" mapper: phonemes, visemes and emotions in, a FaceTrack out, incrementally.

feed() takes events as the synthesizer produces them; viseme keys follow once the
coarticulation context is known, emotion ramps once nothing can interrupt them,
idle life when advance() is called. finish() flushes an utterance. A live session
keeps the track bounded by `track.forget_before()` (the live driver does it, keeping
`live.history` seconds); the mapper's own state is bounded already.
"""

from __future__ import annotations

import logging
import math
from typing import Literal

from pydantic import Field, NonNegativeFloat, PositiveFloat, field_validator

from mimika.pipeline.api import (
    ALL_CHANNELS,
    VISEMES,
    AudioChunk,
    BuildContext,
    Emotion,
    Event,
    FaceTrack,
    Mapper,
    Mark,
    Phoneme,
    Sentence,
    StageConfig,
    Viseme,
    Word,
)
from mimika.pipeline.api import visemes as sets

from .coarticulation import stop_symbols, transparent_symbols, with_overrides
from .emotion import EmotionWriter
from .idle import IdleLife, IdleSettings
from .stream import STOP_HOLD, VisemeStream, Voicing

log = logging.getLogger(__name__)

SPEECH_GAP = 0.35
"""Phonemes closer than this count as one stretch of speech (for idle damping)."""
SPEECH_RAMP = 0.25
EVENT_SLACK = 0.5
"""Events may come this much out of time order (a word's emotion after its first phonemes)."""


def _bare(symbol: str) -> str:
    """The symbol without its stress and length marks."""
    return symbol.strip().lstrip("'\",=%ˈˌ").rstrip("ːˑ:")


def transparent_kind(symbol: str, alphabet: str) -> str:
    """ "h" or "schwa" for the phonemes that may take their neighbours' shape (dominance.yaml's
    `transparent`), else "". Stress and length marks do not count."""
    try:
        alphabet = sets.normalize_alphabet(alphabet)
    except ValueError:
        alphabet = "ipa"
    bare = _bare(symbol)
    for kind, by_alphabet in transparent_symbols().items():
        symbols = by_alphabet.get(alphabet, frozenset())
        if symbol in symbols or bare in symbols:
            return kind
    return ""


def segment_kind(symbol: str, alphabet: str) -> str:
    """transparent_kind(), or "stop" for a stop or affricate (dominance.yaml's `stops`)."""
    kind = transparent_kind(symbol, alphabet)
    if kind:
        return kind
    return (
        "stop" if _bare(symbol) in stop_symbols().get(sets.normalize_alphabet(alphabet), frozenset()) else ""
    )


class DominanceChange(StageConfig):
    """A profile's change to one viseme's dominance (see dominance.yaml)."""

    magnitude: PositiveFloat | None = Field(None, le=10.0)
    before: PositiveFloat | None = Field(None, le=10.0)
    after: PositiveFloat | None = Field(None, le=10.0)
    exponent: float | None = Field(None, ge=0.5, le=3.0)
    deformability: float | None = Field(None, ge=0.0, le=1.0)
    quiet: float | None = Field(None, ge=0.2, le=1.0)
    loud: float | None = Field(None, ge=1.0, le=2.0)
    lead: float | None = Field(None, ge=-0.05, le=0.05)


class VisemeMapper(Mapper["VisemeMapper.Config"]):
    """Canonical visemes with linear or dominance coarticulation, emotion ramps, idle life."""

    class Config(StageConfig):
        coarticulation: Literal["linear", "dominance"] = "dominance"
        anticipation: PositiveFloat = Field(0.045, le=0.3)
        """Dominance width before a segment: its shape starts to show this early (s)."""
        release: PositiveFloat = Field(0.06, le=0.3)
        """Dominance width after a segment (s)."""
        lead: NonNegativeFloat = Field(0.03, le=0.1)
        """The mouth moves to each shape this much before its sound (s), each viseme also by
        its own `lead` in dominance.yaml. With stops starting at their closure, consonants'
        shapes then reach half their peak 26-40 ms (medians by class) before the acoustic
        event (tools/bench_lipsync.py)."""
        transition: PositiveFloat = Field(0.08, le=0.5)
        """Linear model: time to morph from one viseme state to the next (s)."""
        closure: float = Field(0.97, ge=0.0, le=1.0)
        """Weight PP and FF reach whatever their neighbours."""
        closure_time: NonNegativeFloat = Field(0.045, le=0.2)
        """PP and FF hold `closure` at least this long, centred on their sound (s): a
        33 ms /p/ still shows a closed frame at 30 fps."""
        loudness: NonNegativeFloat = Field(0.07, le=0.2)
        """How much the voice's level opens the mouth: open vowels open this share more per
        dB above `loudness_reference` (less below), within their bounds in dominance.yaml
        (`quiet`, `loud`); closures stay shut however loud. 0: the visemes alone."""
        loudness_reference: float = Field(-18.0, ge=-60.0, le=0.0)
        """dBFS of a vowel at which the mouth opens as its viseme says (espeak's at volume
        100, and Piper's, measure -18 in the median)."""
        step: PositiveFloat = Field(0.01, le=0.05)
        """Sampling step of the viseme curves before redundant keys are dropped (s)."""
        emotion_ramp: NonNegativeFloat = 0.25
        """Onset: seconds an emotion takes to come in."""
        emotion_release: NonNegativeFloat | None = None
        """Offset: seconds an emotion takes to go (default: emotion_ramp)."""
        dominance: dict[str, DominanceChange] = Field(default_factory=dict)
        """Per-viseme changes to dominance.yaml, e.g. {PP: {magnitude: 1.2}}."""
        seed: int = 0
        blink: bool = True
        blink_interval: tuple[PositiveFloat, PositiveFloat] = (2.0, 6.0)
        blink_duration: PositiveFloat = Field(0.15, le=1.0)
        gaze: bool = True
        head_motion: bool = True
        breathing: bool = True
        idle_amplitude: NonNegativeFloat = Field(1.0, le=3.0)
        speaking_damping: float = Field(0.5, ge=0.0, le=1.0)

        @field_validator("blink_interval")
        @classmethod
        def _ordered(cls, value: tuple[float, float]) -> tuple[float, float]:
            if value[0] > value[1]:
                raise ValueError(f"[{value[0]}, {value[1]}]: the shortest interval comes first")
            return value

        @field_validator("dominance")
        @classmethod
        def _visemes(cls, value: dict[str, DominanceChange]) -> dict[str, DominanceChange]:
            unknown = sorted(set(value) - set(VISEMES))
            if unknown:
                raise ValueError(f"{', '.join(unknown)}: not a viseme (known: {' '.join(VISEMES)})")
            return value

    def __init__(
        self, config: VisemeMapper.Config | None = None, context: BuildContext | None = None
    ) -> None:
        super().__init__(config, context)
        c = self.config
        table = with_overrides({k: v.model_dump() for k, v in c.dominance.items()})
        self.visemes = VisemeStream(
            self.track,
            c.coarticulation,
            c.anticipation,
            c.release,
            c.lead,
            c.closure,
            c.closure_time,
            c.step,
            c.transition,
            table,
            Voicing(c.loudness, c.loudness_reference) if c.loudness > 0 else None,
        )
        self.lead_in = c.lead + c.anticipation + STOP_HOLD
        release = c.emotion_ramp if c.emotion_release is None else c.emotion_release
        self.emotions = EmotionWriter(self.track, c.emotion_ramp, release)
        idle = IdleSettings(
            c.blink, c.blink_interval, c.blink_duration, c.gaze, c.head_motion, c.breathing, c.idle_amplitude,
            c.speaking_damping,
        )  # fmt: skip
        self.idle = IdleLife(self.track, idle, c.seed, self.speaking)
        self._speech: list[list[float]] = []
        self._horizon = 0.0
        self._bad_alphabets: set[str] = set()

    def new_track(self) -> FaceTrack:
        return FaceTrack(ALL_CHANNELS, defaults={"sil": 1.0})

    def hear(self, chunk: AudioChunk) -> None:
        if self.visemes.voicing is not None:
            self.visemes.voicing.loudness.hear(chunk)

    def feed(self, event: Event) -> None:
        self.track.finished = False
        if isinstance(event, Phoneme):
            self._phoneme(event.symbol, event.alphabet, event.start, event.end)
        elif isinstance(event, Viseme):
            self._add((sets.viseme_from_name(event.name),), event.start, event.end)
        elif isinstance(event, Emotion):
            self.emotions.set(event.start, event.name, event.intensity)
        elif isinstance(event, (Word, Sentence, Mark)):
            pass  # timing only; phonemes carry what the mouth needs
        else:
            log.debug("visemes mapper ignores %r", event)
        self._horizon = max(self._horizon, event.end)
        self.emotions.flush(self._horizon - EVENT_SLACK)

    def _phoneme(self, symbol: str, alphabet: str, start: float, end: float) -> None:
        try:
            sets.normalize_alphabet(alphabet)
        except ValueError:
            if alphabet not in self._bad_alphabets:
                self._bad_alphabets.add(alphabet)
                log.warning("phoneme alphabet '%s' unknown; its symbols are read as IPA", alphabet)
            alphabet = "ipa"
        self._add(sets.phoneme_to_visemes(symbol, alphabet), start, end, segment_kind(symbol, alphabet))

    def _add(self, visemes: tuple[str, ...], start: float, end: float, kind: str = "") -> None:
        self.visemes.add(visemes, start, end, kind)
        if any(v != "sil" for v in visemes) and end > start:
            if self._speech and start - self._speech[-1][1] < SPEECH_GAP:
                self._speech[-1][1] = max(self._speech[-1][1], end)
            else:
                self._speech.append([start, end])
        self.visemes.commit(max(self._horizon, end))

    def finish(self, end_time: float) -> None:
        self.visemes.flush(end_time)
        self.emotions.flush(math.inf)
        self._horizon = max(self._horizon, end_time)
        self.track.finished = True

    def advance(self, until: float) -> None:
        self.idle.advance(until)
        self.emotions.flush(until)
        self._speech = [s for s in self._speech if s[1] + 5.0 >= until] or self._speech[-1:]

    def speaking(self, time: float) -> float:
        """1 while speech is known to sound at `time`, easing to 0 over SPEECH_RAMP around it."""
        best = 0.0
        for start, end in reversed(self._speech):
            if end + SPEECH_RAMP < time:
                break
            if start - SPEECH_RAMP > time:
                continue
            distance = max(start - time, time - end, 0.0)
            best = max(best, 1.0 - distance / SPEECH_RAMP)
        return best
