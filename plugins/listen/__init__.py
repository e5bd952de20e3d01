"""listen: voice in. The `whisper` listener (Whisper, the whisper extra) and the `pocketsphinx` listener (a `listener:` section, `mimika chat
--listen`, serve's `listen` message) finds the user's utterances in a microphone (PulseAudio
natively, PortAudio through sounddevice) or a WAV file, streams partial and final
transcripts, and raises a barge-in when the user speaks over Mimika, gated against what the
sink played so that Mimika's own voice does not (docs/listening.md)."""

from __future__ import annotations

import importlib.util
from typing import Any

from mimika.pipeline.api import Deferred, Register, RegisterSectionCheck, hookimpl

MIMIKA_EXTRA = "listen"
"""What its stages need beyond the core install; `mimika plugins` names it where missing."""


@hookimpl
def mimika_listeners(register: Register) -> None:
    register("pocketsphinx", Deferred(f"{__name__}.sphinx:SphinxListener"))
    register("whisper", Deferred(f"{__name__}.whisper:WhisperListener"))


@hookimpl
def mimika_recognizers(register: Register) -> None:
    """Whisper for whole recordings: `mimika align` without text recognizes the words with it."""
    register("whisper", Deferred(f"{__name__}.whisper_model:WhisperRecognizer"))


@hookimpl
def mimika_section_checks(register: RegisterSectionCheck) -> None:
    register("listener", check_listener_section)


def check_listener_section(profile: Any, registry: Any) -> None:
    """`mimika check`: the `listener:` section validated against its listener's Config."""
    from mimika.pipeline.api import ConfigError, PluginError, validate_section

    where = f"{profile.origin('listener')}: listener"
    section = dict(profile.section("listener"))
    name = section.pop("use", "whisper" if importlib.util.find_spec("faster_whisper") else "pocketsphinx")
    if not isinstance(name, str):
        raise ConfigError(f"{where}.use: must be a listener name (pocketsphinx ...)")
    try:
        factory = registry.get("listener", name).factory
    except PluginError as exc:
        raise ConfigError(f"{where}.use: {exc}") from None
    validate_section(factory.Config, section, where)
