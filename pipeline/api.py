"""The one public surface for plugin authors: a plugin imports the framework from here, and
its own package, nothing else (tests/test_layering.py holds both to it).

The names in `__all__` are the contract; the modules behind them may move between releases.
Among them is `visemes`, the module of viseme sets and phoneme tables that every mapper,
reader and exporter shares. The hooks, the registry and the errors load with this module;
every other name loads on its first use, so a plugin package that imports its hooks from here
stays cheap to load (`mimika --help` imports no numpy, pydantic or yaml).

Two plugins cooperate through the registry, never by importing each other: one registers a
stage or a capability (pipeline/capabilities.py) under a kind and a name, another asks
``context.capability(kind, name)`` for it.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from . import __version__
from .errors import ConfigError, MimikaError, PluginError, StageError, one_line
from .hookspecs import (
    Register,
    RegisterAnimator,
    RegisterAudioSink,
    RegisterExporter,
    RegisterMapper,
    RegisterRenderer,
    RegisterSectionCheck,
    RegisterSynthesizer,
    RegisterTranscriptFormat,
    hookimpl,
)
from .plugins import Deferred, Registry, command_registry, did_you_mean, lazy_attributes, load_registry

if TYPE_CHECKING:  # each loaded on first use, below
    from . import visemes
    from .audio import concat_chunks, read_wav, wav_info, write_wav
    from .capabilities import Aligned, Aligner, GpuFace, Page, Phonemizer, Recognizer, Shading, VoiceChoice
    from .channels import ALL_CHANNELS, EXPRESSIONS, VISEMES
    from .cli.inputs import read_optional_text
    from .cli.lazy import LazyCommand
    from .clock import Clock, ManualClock, WallClock
    from .emotions import canonical_emotion, known_emotion_names
    from .events import AudioChunk, Emotion, Event, Mark, Phoneme, Sentence, Viseme, Word, events_end
    from .files import atomic_output, check_output_file, check_regular_file, read_limited
    from .limits import ENV_PREFIX, check_media_seconds, limit
    from .live import LiveDriver, Utterance
    from .pieces import (
        WORD_PATTERN,
        SpeakPiece,
        SpokenPiece,
        aligned_piece,
        break_seconds,
        marker_events,
        match_word_groups,
        speech_pieces,
        stream_pieces,
    )
    from .profile import STAGE_SECTIONS, Profile, load_profile, validate_section
    from .recording import write_recording
    from .runner import Pipeline, build_pipeline, run_offline, synthesize_all
    from .scene import VERTEX_FLOATS, AudioTrack, Mesh, PartTopology, Scene
    from .signals import Terminated, hold_signals_in, signals_deferred, terminate_cleanly
    from .sinks import PacedSink, PlacedSink, PlaybackBuffer, fade_ramp
    from .stages import (
        Animator,
        AudioSink,
        BuildContext,
        ConfigT,
        Mapper,
        Renderer,
        Stage,
        StageConfig,
        Synthesizer,
        Timing,
    )
    from .text import (
        Break,
        EmotionMarker,
        MarkedText,
        Marker,
        NamedMark,
        SsmlText,
        TextError,
        check_text,
        parse_marked_text,
        speakable_text,
    )
    from .track import FaceTrack
    from .transcript import (
        DEFAULT_SAMPLE_RATE,
        JsonBudget,
        MimikaFormat,
        Transcript,
        TranscriptFormat,
        check_transcript,
        confine_audio,
        load_json_line,
        load_transcript,
        pick_format,
        pick_writer,
        write_transcript,
    )
    from .view import CameraConfig, LightConfig, LightsConfig, ViewConfig

_LAZY: dict[str, str] = {
    "visemes": "",
    "concat_chunks": ".audio",
    "read_wav": ".audio",
    "wav_info": ".audio",
    "write_wav": ".audio",
    "Aligned": ".capabilities",
    "Aligner": ".capabilities",
    "GpuFace": ".capabilities",
    "Page": ".capabilities",
    "Phonemizer": ".capabilities",
    "Recognizer": ".capabilities",
    "Shading": ".capabilities",
    "VoiceChoice": ".capabilities",
    "ALL_CHANNELS": ".channels",
    "EXPRESSIONS": ".channels",
    "VISEMES": ".channels",
    "read_optional_text": ".cli.inputs",
    "LazyCommand": ".cli.lazy",
    "Clock": ".clock",
    "ManualClock": ".clock",
    "WallClock": ".clock",
    "canonical_emotion": ".emotions",
    "known_emotion_names": ".emotions",
    "AudioChunk": ".events",
    "Emotion": ".events",
    "Event": ".events",
    "Mark": ".events",
    "Phoneme": ".events",
    "Sentence": ".events",
    "Viseme": ".events",
    "Word": ".events",
    "events_end": ".events",
    "atomic_output": ".files",
    "check_output_file": ".files",
    "check_regular_file": ".files",
    "read_limited": ".files",
    "ENV_PREFIX": ".limits",
    "check_media_seconds": ".limits",
    "limit": ".limits",
    "LiveDriver": ".live",
    "Utterance": ".live",
    "Profile": ".profile",
    "STAGE_SECTIONS": ".profile",
    "load_profile": ".profile",
    "validate_section": ".profile",
    "write_recording": ".recording",
    "Pipeline": ".runner",
    "build_pipeline": ".runner",
    "run_offline": ".runner",
    "synthesize_all": ".runner",
    "AudioTrack": ".scene",
    "Mesh": ".scene",
    "PartTopology": ".scene",
    "Scene": ".scene",
    "VERTEX_FLOATS": ".scene",
    "Terminated": ".signals",
    "hold_signals_in": ".signals",
    "signals_deferred": ".signals",
    "terminate_cleanly": ".signals",
    "PacedSink": ".sinks",
    "PlacedSink": ".sinks",
    "PlaybackBuffer": ".sinks",
    "fade_ramp": ".sinks",
    "Animator": ".stages",
    "AudioSink": ".stages",
    "BuildContext": ".stages",
    "ConfigT": ".stages",
    "Mapper": ".stages",
    "Renderer": ".stages",
    "Stage": ".stages",
    "StageConfig": ".stages",
    "Synthesizer": ".stages",
    "Timing": ".stages",
    "WORD_PATTERN": ".pieces",
    "SpeakPiece": ".pieces",
    "SpokenPiece": ".pieces",
    "aligned_piece": ".pieces",
    "stream_pieces": ".pieces",
    "break_seconds": ".pieces",
    "marker_events": ".pieces",
    "match_word_groups": ".pieces",
    "speech_pieces": ".pieces",
    "Break": ".text",
    "EmotionMarker": ".text",
    "MarkedText": ".text",
    "Marker": ".text",
    "NamedMark": ".text",
    "SsmlText": ".text",
    "TextError": ".text",
    "check_text": ".text",
    "parse_marked_text": ".text",
    "speakable_text": ".text",
    "FaceTrack": ".track",
    "DEFAULT_SAMPLE_RATE": ".transcript",
    "JsonBudget": ".transcript",
    "MimikaFormat": ".transcript",
    "Transcript": ".transcript",
    "TranscriptFormat": ".transcript",
    "check_transcript": ".transcript",
    "confine_audio": ".transcript",
    "load_json_line": ".transcript",
    "load_transcript": ".transcript",
    "pick_format": ".transcript",
    "pick_writer": ".transcript",
    "write_transcript": ".transcript",
    "CameraConfig": ".view",
    "LightConfig": ".view",
    "LightsConfig": ".view",
    "ViewConfig": ".view",
}
"""Each lazily loaded name and its module ("" for a module of the framework itself)."""


def __getattr__(name: str) -> object:
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    module = _LAZY[name]
    value = importlib.import_module(module or f".{name}", __package__)
    if module:
        value = getattr(value, name)
    globals()[name] = value
    return value


__all__ = [
    "ALL_CHANNELS",
    "DEFAULT_SAMPLE_RATE",
    "ENV_PREFIX",
    "EXPRESSIONS",
    "STAGE_SECTIONS",
    "VERTEX_FLOATS",
    "VISEMES",
    "WORD_PATTERN",
    "Aligned",
    "Aligner",
    "Animator",
    "AudioChunk",
    "AudioSink",
    "AudioTrack",
    "Break",
    "BuildContext",
    "CameraConfig",
    "Clock",
    "ConfigError",
    "ConfigT",
    "Deferred",
    "Emotion",
    "EmotionMarker",
    "Event",
    "FaceTrack",
    "GpuFace",
    "JsonBudget",
    "LazyCommand",
    "LightConfig",
    "LightsConfig",
    "LiveDriver",
    "ManualClock",
    "Mapper",
    "Mark",
    "MarkedText",
    "Marker",
    "Mesh",
    "MimikaError",
    "MimikaFormat",
    "NamedMark",
    "PacedSink",
    "Page",
    "PartTopology",
    "Phoneme",
    "Phonemizer",
    "Pipeline",
    "PlacedSink",
    "PlaybackBuffer",
    "PluginError",
    "Profile",
    "Recognizer",
    "Register",
    "RegisterAnimator",
    "RegisterAudioSink",
    "RegisterExporter",
    "RegisterMapper",
    "RegisterRenderer",
    "RegisterSectionCheck",
    "RegisterSynthesizer",
    "RegisterTranscriptFormat",
    "Registry",
    "Renderer",
    "Scene",
    "Sentence",
    "Shading",
    "SpeakPiece",
    "SpokenPiece",
    "SsmlText",
    "Stage",
    "StageConfig",
    "StageError",
    "Synthesizer",
    "Terminated",
    "TextError",
    "Timing",
    "Transcript",
    "TranscriptFormat",
    "Utterance",
    "ViewConfig",
    "Viseme",
    "VoiceChoice",
    "WallClock",
    "Word",
    "__version__",
    "aligned_piece",
    "atomic_output",
    "break_seconds",
    "build_pipeline",
    "canonical_emotion",
    "check_media_seconds",
    "check_output_file",
    "check_regular_file",
    "check_text",
    "check_transcript",
    "command_registry",
    "concat_chunks",
    "confine_audio",
    "did_you_mean",
    "events_end",
    "fade_ramp",
    "hold_signals_in",
    "hookimpl",
    "known_emotion_names",
    "lazy_attributes",
    "limit",
    "load_json_line",
    "load_profile",
    "load_registry",
    "load_transcript",
    "marker_events",
    "match_word_groups",
    "one_line",
    "parse_marked_text",
    "pick_format",
    "pick_writer",
    "read_limited",
    "read_optional_text",
    "read_wav",
    "run_offline",
    "signals_deferred",
    "speakable_text",
    "speech_pieces",
    "stream_pieces",
    "synthesize_all",
    "terminate_cleanly",
    "validate_section",
    "visemes",
    "wav_info",
    "write_recording",
    "write_transcript",
    "write_wav",
]
