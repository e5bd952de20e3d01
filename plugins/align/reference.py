"""The text spoken by espeak: the reference recording whose phoneme times are exact."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mimika.pipeline.api import AudioChunk, BuildContext, Event, MarkedText

DEFAULT_RATE = 175


@dataclass(frozen=True)
class Reference:
    samples: np.ndarray
    rate: int
    events: tuple[Event, ...]
    """Phonemes (tiling the audio), words, sentences, marks and emotions, in seconds."""


def speak(text: MarkedText, voice: str, rate: int = DEFAULT_RATE, alphabet: str = "espeak") -> Reference:
    """Synthesize `text` whole; ConfigError for an unknown voice or empty text."""
    espeak = BuildContext().capability("synthesizer", "espeak")  # the espeak plugin's, by the registry
    synth = espeak(espeak.Config(voice=voice, rate=rate, alphabet=alphabet))
    chunks: list[np.ndarray] = []
    events: list[Event] = []
    for item in synth.synthesize(text):
        if isinstance(item, AudioChunk):
            chunks.append(item.samples)
        else:
            events.append(item)
    samples = np.concatenate(chunks) if chunks else np.zeros(0, np.float32)
    return Reference(samples, synth.sample_rate, tuple(events))
