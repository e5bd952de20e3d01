"""Builds a Pipeline from a profile and runs it offline: time is frame / fps.

The offline driver is deterministic: it synthesizes the whole utterance, maps it,
then poses and draws every frame at its exact media time, so the same input gives
the same frames and the same audio, run after run.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

import numpy as np

from .audio import concat_chunks
from .blas import limit_blas_threads
from .errors import ConfigError
from .events import AudioChunk, Event, Phoneme, Viseme, events_end, shift
from .plugins import Registry, load_registry
from .profile import STAGE_SECTIONS, Profile, load_profile
from .scene import AudioTrack, Scene
from .signals import Interrupted
from .stages import Animator, AudioSink, BuildContext, Mapper, Renderer, Stage, Synthesizer
from .text import MarkedText
from .transcript import Transcript
from .view import fit_detail

log = logging.getLogger(__name__)


@dataclass
class Pipeline:
    """The five stages of one run, built fresh from a profile."""

    profile: Profile
    registry: Registry
    synthesizer: Synthesizer
    mapper: Mapper
    animator: Animator
    renderer: Renderer
    audio: AudioSink

    def stages(self) -> list[Stage]:
        return [self.synthesizer, self.mapper, self.animator, self.renderer, self.audio]

    def close(self) -> None:
        for stage in reversed(self.stages()):
            stage.close()


def build_pipeline(
    profile_name: str = "default",
    overrides: Iterable[str] = (),
    registry: Registry | None = None,
    base_dir: Path | None = None,
) -> Pipeline:
    """A fresh plugin manager (unless `registry` is given), a validated profile, built stages."""
    limit_blas_threads()
    registry = registry or load_registry()
    profile = load_profile(profile_name, registry, overrides)
    context = BuildContext(registry=registry, base_dir=base_dir or Path.cwd())
    built: dict[str, Stage] = {}
    try:
        for section in STAGE_SECTIONS:
            spec = profile.stages[section]
            built[section] = spec.factory(spec.config, context)
    except BaseException:
        for stage in built.values():
            stage.close()
        raise
    # each section's factory was registered through its own kind's hook (RegisterSynthesizer ...)
    return Pipeline(
        profile,
        registry,
        synthesizer=cast(Synthesizer, built["synthesizer"]),
        mapper=cast(Mapper, built["mapper"]),
        animator=cast(Animator, built["animator"]),
        renderer=cast(Renderer, built["renderer"]),
        audio=cast(AudioSink, built["audio"]),
    )


@dataclass
class RunResult:
    duration: float
    frames: int
    events: tuple[Event, ...]
    audio: AudioTrack | None
    seconds: dict[str, float] = field(default_factory=dict)
    """Wall time spent per phase: synthesize, map, render."""

    def transcript(self, text: str = "", alphabet: str = "espeak", timing: str = "exact") -> Transcript:
        return Transcript(
            events=self.events,
            sample_rate=self.audio.sample_rate if self.audio else 22050,
            text=text,
            alphabet=alphabet,
            timing=timing,
            duration=self.duration,
        )


Progress = Callable[[int, int, float], None]
"""Called as progress(frames_done, frames_total, wall_seconds_so_far)."""


def synthesize_all(synthesizer: Synthesizer, text: MarkedText) -> tuple[list[AudioChunk], list[Event]]:
    """All of a text's audio chunks and events at once, for what needs the whole utterance (align, record)."""
    chunks: list[AudioChunk] = []
    events: list[Event] = []
    for item in synthesizer.synthesize(text):
        if isinstance(item, AudioChunk):
            chunks.append(item)
        else:
            events.append(item)
    events.sort(key=lambda e: e.start)
    return chunks, events


def with_lead_in(
    chunks: list[AudioChunk], events: list[Event], lead_in: float, fps: float
) -> tuple[list[AudioChunk], list[Event], float]:
    """The audio and events later by whole frames of silence when the first sound comes
    sooner than `lead_in` (the mapper's Mapper.lead_in): the mouth moves before its sound,
    and a render that starts with the sound would cut the first consonant's shape."""
    sounds = [e.start for e in events if isinstance(e, (Phoneme, Viseme))]
    if not sounds or lead_in <= min(sounds):
        return chunks, events, 0.0
    frames = math.ceil((lead_in - min(sounds)) * fps - 1e-9)
    rate = chunks[0].sample_rate if chunks else 0
    seconds = round(frames / fps * rate) / rate if rate else frames / fps
    moved = [shift(e, seconds) for e in events]
    if not chunks:
        return chunks, moved, seconds
    pad = round(seconds * rate)
    silence = AudioChunk(np.zeros(pad, np.float32), 0, rate)
    later = [AudioChunk(c.samples, c.start_sample + pad, c.sample_rate) for c in chunks]
    return [silence, *later], moved, seconds


def run_offline(pipeline: Pipeline, text: MarkedText, progress: Progress | None = None) -> RunResult:
    """Synthesize, map, and render every frame at media time frame / fps."""
    seconds: dict[str, float] = {}
    started = time.perf_counter()
    chunks, events = synthesize_all(pipeline.synthesizer, text)
    seconds["synthesize"] = time.perf_counter() - started
    fps = float(getattr(pipeline.renderer.config, "fps", 30.0))
    lead_in = 0.0
    if pipeline.synthesizer.timing == "exact":  # a user's recording keeps its own timeline
        chunks, events, lead_in = with_lead_in(chunks, events, pipeline.mapper.lead_in, fps)
    sample_rate = chunks[0].sample_rate if chunks else pipeline.synthesizer.sample_rate
    samples = concat_chunks(chunks)
    # Without audio (a silent transcription), its own length if it knows one, else the events' end.
    duration = (
        len(samples) / sample_rate
        if chunks
        else getattr(pipeline.synthesizer, "duration", events_end(events) - lead_in) + lead_in
    )
    if duration <= 0:
        raise ConfigError("nothing to render: the synthesizer produced no audio and no events")

    sink = pipeline.audio
    sink.open(sample_rate)
    for chunk in chunks:
        sink.write(chunk)

    started = time.perf_counter()
    track = pipeline.mapper.map(events, duration, chunks)
    pipeline.animator.bind(track)
    seconds["map"] = time.perf_counter() - started

    frames = max(1, math.ceil(duration * fps - 1e-9))
    audio = AudioTrack(samples, sample_rate) if chunks else None
    fit_detail(pipeline.animator, pipeline.renderer)
    scene = Scene(parts=pipeline.animator.topology(), duration=frames / fps, audio=audio)
    started = time.perf_counter()
    pipeline.renderer.open(scene)
    try:
        for index in range(frames):
            media_time = index / fps
            pipeline.renderer.draw(pipeline.animator.mesh_at(media_time), media_time)
            if progress is not None:
                progress(index + 1, frames, time.perf_counter() - started)
    except BaseException as exc:
        pipeline.renderer.abort()
        sink.close()
        if isinstance(exc, KeyboardInterrupt):
            raise Interrupted("interrupted; no output was written") from None
        raise
    pipeline.renderer.close()
    sink.close()
    seconds["render"] = time.perf_counter() - started
    return RunResult(duration, frames, tuple(events), audio, seconds)
