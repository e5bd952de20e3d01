"""The one public surface for plugin authors: import from here, not from pipeline's modules.

Everything a stage plugin needs is named below; the modules behind these names may move
between releases, these names will not. The built-in plugins use this module too.
"""

from __future__ import annotations

from .channels import EXPRESSIONS, VISEMES
from .clock import Clock, ManualClock, WallClock
from .emotions import canonical_emotion, known_emotion_names
from .errors import ConfigError, MimikaError, PluginError, StageError
from .events import AudioChunk, Emotion, Event, Mark, Phoneme, Sentence, Viseme, Word, events_end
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
from .plugins import Registry, load_registry
from .scene import VERTEX_FLOATS, AudioTrack, Mesh, PartTopology, Scene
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
from .text import MarkedText, TextError, parse_marked_text
from .track import FaceTrack
from .transcript import Transcript, TranscriptFormat

__all__ = [
    "EXPRESSIONS",
    "VERTEX_FLOATS",
    "VISEMES",
    "Animator",
    "AudioChunk",
    "AudioSink",
    "AudioTrack",
    "BuildContext",
    "Clock",
    "ConfigError",
    "ConfigT",
    "Emotion",
    "Event",
    "FaceTrack",
    "ManualClock",
    "Mapper",
    "Mark",
    "MarkedText",
    "Mesh",
    "MimikaError",
    "PartTopology",
    "Phoneme",
    "PluginError",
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
    "Stage",
    "StageConfig",
    "StageError",
    "Synthesizer",
    "TextError",
    "Timing",
    "Transcript",
    "TranscriptFormat",
    "Viseme",
    "WallClock",
    "Word",
    "canonical_emotion",
    "events_end",
    "hookimpl",
    "known_emotion_names",
    "load_registry",
    "parse_marked_text",
]
