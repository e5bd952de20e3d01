"""Build-time hooks. Each takes a `register` callback, as simonw/llm's do; none runs per frame.

Every hook below is called once per plugin when a pipeline's plugin manager is built
(`pipeline.plugins.build_registry`), before any profile is read. A hook that raises is
reported and its registrations are skipped (fatal under MIMIKA_STRICT_PLUGINS=1), so keep
imports of heavy or optional dependencies out of the plugin's top level: register a factory
by name, ``register("printer", Deferred("my_plugin.printer:Printer"))``, and it is imported
when a run first builds it (a failed import is then that plugin's one-line error). Two
plugins registering the same name for one kind is an error that names both.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pluggy

if TYPE_CHECKING:
    from .plugins import Deferred, Registry
    from .profile import Profile
    from .stages import Animator, AudioSink, Mapper, Renderer, Synthesizer
    from .track import FaceTrack
    from .transcript import Transcript, TranscriptFormat

hookspec = pluggy.HookspecMarker("mimika")
hookimpl = pluggy.HookimplMarker("mimika")

Register = Callable[[str, Any], None]
"""register(name, factory): the callback every registering hook receives; the factory may be
a `Deferred` one, named rather than imported."""
RegisterSynthesizer = Callable[[str, "type[Synthesizer] | Deferred"], None]
RegisterMapper = Callable[[str, "type[Mapper] | Deferred"], None]
RegisterAnimator = Callable[[str, "type[Animator] | Deferred"], None]
RegisterRenderer = Callable[[str, "type[Renderer] | Deferred"], None]
RegisterAudioSink = Callable[[str, "type[AudioSink] | Deferred"], None]
RegisterTranscriptFormat = Callable[[str, "TranscriptFormat | Deferred"], None]

Exporter = Callable[["Transcript", "FaceTrack | None", Path, float, "Registry | None"], None]
"""export(transcript, track, path, fps, registry): what `render --export` calls."""
SectionCheck = Callable[["Profile", "Registry"], None]
"""check(profile, registry): what `mimika check` calls for a section the profile has."""
RegisterExporter = Callable[[str, "Exporter | Deferred"], None]
RegisterSectionCheck = Callable[[str, "SectionCheck | Deferred"], None]


@hookspec
def mimika_synthesizers(register: RegisterSynthesizer) -> None:
    """Register text-to-speech stages.

    :param register: call ``register("espeak", EspeakSynthesizer)`` once per synthesizer; the
        factory is a :class:`~pipeline.stages.Synthesizer` subclass, built with its parsed
        ``Config`` and a ``BuildContext`` when a profile names it under ``synthesizer.use``.
    """


@hookspec
def mimika_mappers(register: RegisterMapper) -> None:
    """Register event-to-FaceTrack stages.

    :param register: ``register("visemes", VisemeMapper)``; the factory is a
        :class:`~pipeline.stages.Mapper` subclass, chosen by ``mapper.use``.
    """


@hookspec
def mimika_animators(register: RegisterAnimator) -> None:
    """Register FaceTrack-to-mesh stages.

    :param register: ``register("nurbs", NurbsAnimator)``; the factory is an
        :class:`~pipeline.stages.Animator` subclass, chosen by ``animator.use``.
    """


@hookspec
def mimika_renderers(register: RegisterRenderer) -> None:
    """Register mesh-to-pixels stages (files, windows, or nothing at all).

    :param register: ``register("video", VideoRenderer)``; the factory is a
        :class:`~pipeline.stages.Renderer` subclass, chosen by ``renderer.use``.
    """


@hookspec
def mimika_audio_sinks(register: RegisterAudioSink) -> None:
    """Register audio outputs; the chosen one owns the clock the face follows.

    :param register: ``register("wav", WavSink)``; the factory is an
        :class:`~pipeline.stages.AudioSink` subclass, chosen by ``audio.use``.
    """


@hookspec
def mimika_transcript_formats(register: RegisterTranscriptFormat) -> None:
    """Register readers and writers of recorded transcriptions (``--transcript``, ``--export``).

    :param register: ``register("rhubarb-json", fmt)``; ``fmt`` is an object following the
        :class:`~pipeline.transcript.TranscriptFormat` protocol (an instance, not a class).
    """


@hookspec
def mimika_face_models(register: Register) -> None:
    """Register head models the nurbs animator can load by name (``animator.model``).

    :param register: ``register("head", path_or_loader)``: a path to a model file, or a
        callable returning a loaded model.
    """


@hookspec
def mimika_responders(register: Register) -> None:
    """Register what the assistant answers a user's line with (``responder.use``, ``-r``).

    :param register: ``register("echo", EchoResponder)``: a responder class built with its
        profile section.
    """


@hookspec
def mimika_listeners(register: Register) -> None:
    """Register speech recognizers the assistant listens with (``listener.use``, ``chat --listen``).

    :param register: ``register("pocketsphinx", SphinxListener)``: a listener class built with
        its profile section (validated against its ``Config``) and a ``BuildContext``; it
        captures from a source, finds utterances and streams partial and final transcripts.
    """


@hookspec
def mimika_exporters(register: RegisterExporter) -> None:
    """Register writers of a run's lip sync to other tools' files (``render --export``).

    :param register: ``register("lipsync", export_run)``; the callable takes
        ``(transcript, track, path, fps, registry)`` and picks the format by the path.
    """


@hookspec
def mimika_phonemizers(register: Register) -> None:
    """Register text-to-phoneme converters other plugins ask for by name
    (``context.capability("phonemizer", "espeak")``).

    :param register: ``register("espeak", EspeakPhonemizer)``: called with no arguments, it
        returns a :class:`mimika.pipeline.api.Phonemizer`.
    """


@hookspec
def mimika_aligners(register: Register) -> None:
    """Register forced aligners of recordings with their text (``context.capability("aligner", ...)``).

    :param register: ``register("espeak-dtw", align_espeak)``: a :class:`mimika.pipeline.api.Aligner`.
    """


@hookspec
def mimika_recognizers(register: Register) -> None:
    """Register speech recognizers of whole recordings (``context.capability("recognizer", ...)``):
    `mimika align` without text recognizes the words first.

    :param register: ``register("whisper", WhisperRecognizer)``: called with no arguments, it
        returns a :class:`mimika.pipeline.api.Recognizer`.
    """


@hookspec
def mimika_shadings(register: Register) -> None:
    """Register shading that renderers elsewhere share (``context.capability("shading", "glsl")``).

    :param register: ``register("glsl", GlslShading)``: called with no arguments, it returns a
        :class:`mimika.pipeline.api.Shading`.
    """


@hookspec
def mimika_pages(register: Register) -> None:
    """Register pages the assistant's server serves to browsers beside its protocol
    (``mimika serve --web``).

    :param register: ``register("web", WebSide)``; ``WebSide(assistant, loopback_only=...)``
        is a :class:`mimika.pipeline.api.Page`.
    """


@hookspec
def mimika_section_checks(register: RegisterSectionCheck) -> None:
    """Register checks of profile sections a plugin owns beyond the stages (``mimika check``).

    :param register: ``register("responder", check)``; ``check(profile, registry)`` raises
        ConfigError naming the file and key when the section is wrong. It runs only when
        the profile has that section.
    """


@hookspec
def mimika_commands(cli: Any) -> None:
    """Add click commands to the ``mimika`` group.

    Called once when the command line starts, before arguments are parsed, so it must be
    cheap: import a command's module inside the hook, not at the plugin's top level.

    :param cli: the ``click.Group`` to call ``cli.add_command(...)`` on.
    """
