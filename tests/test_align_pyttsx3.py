"""pyttsx3 with `timing: aligned`: its own audio aligned with its own text by espeak + DTW."""

from __future__ import annotations

import ctypes.util
import sys

import numpy as np
from ci import missing

from mimika.pipeline.events import Emotion, Phoneme, Word
from mimika.pipeline.text import parse_marked_text
from mimika.plugins.espeak.synth import EspeakSynthesizer
from mimika.plugins.pyttsx3_tts.accuracy import boundary_errors
from mimika.plugins.pyttsx3_tts.synth import Pyttsx3Synthesizer

if sys.platform.startswith("linux") and not ctypes.util.find_library("espeak-ng"):
    missing("pyttsx3's espeak driver needs the system package libespeak-ng1", module=True)


def exact_phonemes(text: str, rate: int) -> tuple[int, list[Phoneme]]:
    """espeak's own phoneme times for `text` at `rate`, and its length in samples."""
    items = list(EspeakSynthesizer(EspeakSynthesizer.Config(voice="en-us", rate=rate)).synthesize(text))
    return sum(len(c.samples) for c in items if hasattr(c, "samples")), [
        e for e in items if isinstance(e, Phoneme)
    ]


def test_aligned_timing_matches_espeaks_exact_events():
    text = "We will walk with Will when [joy] the weather is warm."
    aligned = Pyttsx3Synthesizer(Pyttsx3Synthesizer.Config(voice="en-us", rate=175, timing="aligned"))
    assert aligned.timing == "aligned"
    items = list(aligned.synthesize(parse_marked_text(text)))
    events = [e for e in items if not hasattr(e, "samples")]
    samples = sum(len(c.samples) for c in items if hasattr(c, "samples"))
    # pyttsx3's espeak driver speaks now and then at its own default rate, 200, whatever was set
    # (seen twice in this project's runs: 48274 samples, not 54444); the alignment must then follow
    # that audio, so the truth is espeak's at the rate whose length the audio has
    truth = min(
        (exact_phonemes(text, rate) for rate in (175, 200)),
        key=lambda found: abs(found[0] - samples),
    )[1]
    phonemes = [e for e in events if isinstance(e, Phoneme)]
    errors = boundary_errors(phonemes, truth) * 1000
    # what a failure needs to be explained: the two recordings' lengths and where each starts
    seen = f"{samples} samples, {len(phonemes)} vs {len(truth)} phonemes, errors {np.round(errors[:12])}"
    seen += (
        f", starts {[round(p.start, 3) for p in phonemes[:6]]} vs {[round(p.start, 3) for p in truth[:6]]}"
    )
    assert errors.size > 20 and np.median(errors) <= 15, seen
    words = [e for e in events if isinstance(e, Word)]
    assert [w.text for w in words] == [
        "We",
        "will",
        "walk",
        "with",
        "Will",
        "when",
        "the",
        "weather",
        "is",
        "warm",
    ]
    (emotion,) = [e for e in events if isinstance(e, Emotion)]
    assert emotion.start == next(w.start for w in words if w.text == "the")
