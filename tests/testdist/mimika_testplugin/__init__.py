"""Small real stages for the framework's own tests: a tone synthesizer, a one-channel
mapper and a one-triangle animator. Registered through entry points like any plugin."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from mimika.pipeline.events import AudioChunk, Emotion, Event, Phoneme, Word
from mimika.pipeline.hookspecs import hookimpl
from mimika.pipeline.scene import Mesh, PartTopology
from mimika.pipeline.stages import Animator, Mapper, StageConfig, Synthesizer
from mimika.pipeline.text import EmotionMarker, MarkedText
from mimika.pipeline.track import FaceTrack


class ToneSynthesizer(Synthesizer):
    """Each word is a tone burst of 0.2 s, its letters evenly timed phonemes; gaps of 0.05 s."""

    class Config(StageConfig):
        pitch: float = 220.0
        chunk: int = 1024

    sample_rate = 16000

    def synthesize(self, text: MarkedText) -> Iterator[AudioChunk | Event]:
        rate, cursor, audio = self.sample_rate, 0, []
        emotions = sorted(text.emotions, key=lambda m: m.position)
        for index, word in _words(text.text):
            while emotions and emotions[0].position <= index:
                marker: EmotionMarker = emotions.pop(0)
                yield Emotion(cursor / rate, marker.name, marker.intensity)
            start, length = cursor, round(0.2 * rate)
            t = np.arange(length) / rate
            audio.append((0.3 * np.sin(2 * math.pi * self.config.pitch * t)).astype(np.float32))
            audio.append(np.zeros(round(0.05 * rate), np.float32))
            yield Word(start / rate, (start + length) / rate, word, text.source_position(index))
            step = length / len(word)
            for k, letter in enumerate(word):
                yield Phoneme((start + k * step) / rate, (start + (k + 1) * step) / rate, letter.lower())
            cursor += length + round(0.05 * rate)
        for marker in emotions:
            yield Emotion(cursor / rate, marker.name, marker.intensity)
        samples = np.concatenate(audio) if audio else np.zeros(0, np.float32)
        for begin in range(0, len(samples), self.config.chunk):
            yield AudioChunk(samples[begin : begin + self.config.chunk], begin, rate)


def _words(text: str):
    index = 0
    for word in text.split():
        index = text.index(word, index)
        stripped = "".join(ch for ch in word if ch.isalnum())
        if stripped:
            yield index, stripped
        index += len(word)


class OpenMapper(Mapper):
    """One channel, "open": 1 while a vowel is sounded, ramping linearly in 40 ms."""

    def new_track(self) -> FaceTrack:
        track = FaceTrack(["open", "joy"])
        track.add_key("open", 0.0, 0.0)
        track.add_key("joy", 0.0, 0.0)
        return track

    def feed(self, event: Event) -> None:
        if isinstance(event, Phoneme):
            value = 1.0 if event.symbol in "aeiou" else 0.2
            self.track.add_key("open", event.start + 0.001, value)
            self.track.add_key("open", event.end, value)
        elif isinstance(event, Emotion):
            self.track.add_key("joy", event.start + 0.001, event.intensity if event.name == "joy" else 0.0)


class TriangleAnimator(Animator):
    """A triangle whose lower corner drops as the mouth opens."""

    def __init__(self, config=None, context=None) -> None:
        super().__init__(config, context)
        self.track: FaceTrack | None = None

    def bind(self, track: FaceTrack) -> None:
        self.track = track

    def topology(self) -> tuple[PartTopology, ...]:
        uv = np.array([[0, 0], [1, 0], [0.5, 1]], np.float32)
        return (PartTopology("triangle", np.array([[0, 1, 2]], np.uint32), uv),)

    def mesh_at(self, time: float) -> Mesh:
        opening = self.track.value("open", time) if self.track else 0.0
        vertices = np.zeros((3, 6), np.float32)
        vertices[:, :3] = [[-1, 0, 0], [1, 0, 0], [0, -0.2 - opening, 0]]
        vertices[:, 5] = 1.0
        return Mesh((vertices,), time=time)


@hookimpl
def mimika_synthesizers(register):
    register("tone", ToneSynthesizer)


@hookimpl
def mimika_mappers(register):
    register("open", OpenMapper)


@hookimpl
def mimika_animators(register):
    register("triangle", TriangleAnimator)
