"""Voice in for the assistant: a listener's transcripts become turns, its barge-ins interrupt.

The listener comes from the registry (kind `listener`, the profile's `listener:` section),
so this module knows no recognizer: it starts the listener against the live sink (whose
output the listener gates barge-ins against), and routes what it hears: a barge-in while
Mimika speaks calls `on_barge_in` (chat and serve stop the reply and drop its turn), a
final transcript with words calls `on_turn`, and every event goes to `on_event` (the
terminal, the WebSocket clients). Events come on the listener's thread.
"""

from __future__ import annotations

import importlib.util
import logging
import threading
from collections.abc import Callable
from typing import Any

from mimika.pipeline.api import (
    BuildContext,
    CaptureSource,
    ConfigError,
    PluginError,
    Profile,
    Registry,
    validate_section,
)

log = logging.getLogger(__name__)

DEFAULT_LISTENER = "pocketsphinx"
"""The listener of a section that names none, where the whisper extra is not installed."""


def default_listener() -> str:
    """whisper where faster-whisper is installed (it mishears far fewer words), else pocketsphinx."""
    return "whisper" if importlib.util.find_spec("faster_whisper") is not None else DEFAULT_LISTENER


def build_listener(
    registry: Registry, profile: Profile | None, settings: dict[str, Any] | None = None
) -> Any:
    """The listener the profile's `listener:` section names (`default_listener()` if none), with
    `settings` (from the command line) over the section's; its options validated."""
    section = dict(profile.section("listener")) if profile is not None else {}
    section.update(settings or {})
    where = f"{profile.origin('listener')}: listener" if profile is not None else "listener"
    name = section.pop("use", default_listener())
    if not isinstance(name, str):
        raise ConfigError(f"{where}.use: must be a listener name ({DEFAULT_LISTENER} ...)")
    try:
        factory = registry.get("listener", name).factory
    except PluginError as exc:
        raise ConfigError(f"{where}.use: {exc}") from None
    config = validate_section(factory.Config, section, where)
    return factory(config, BuildContext(registry=registry))


class VoiceInput:
    """One listener attached to one assistant."""

    def __init__(
        self,
        assistant: Any,
        listener: Any,
        on_turn: Callable[[str], None],
        on_barge_in: Callable[[], None] | None = None,
        on_event: Callable[[Any], None] | None = None,
        source: CaptureSource | None = None,
    ) -> None:
        """`source`: where the audio comes from instead of the listener's own (a page's
        microphone: page_mic.py)."""
        self.assistant, self.listener, self.source = assistant, listener, source
        self.on_turn, self.on_barge_in = on_turn, on_barge_in or assistant.interrupt
        self.on_event = on_event or (lambda event: None)
        self.ended = threading.Event()
        self.error: str | None = None
        self.barge_ins = 0

    def start(self) -> VoiceInput:
        sink = getattr(getattr(self.assistant, "driver", None), "sink", None)
        self.listener.start(self._event, sink, self.source)
        return self

    def close(self) -> None:
        self.listener.close()

    def _event(self, event: Any) -> None:
        kind = event.kind
        if kind == "barge_in":
            if not self.assistant.idle():
                self.barge_ins += 1
                self.on_barge_in()
        elif kind == "ended":
            self.error = event.error
            self.ended.set()
        self.on_event(event)
        if kind == "final" and event.text.strip():
            self.on_turn(event.text.strip())


def listen_message(event: Any) -> dict[str, Any] | None:
    """A listener's event as the protocol's JSON object (docs/protocol.md), or None."""
    kind = event.kind
    if kind == "speech":
        return {"type": "speech", "start": event.start, "mono": event.mono}
    if kind == "partial":
        return {"type": "partial", "text": event.text, "mono": event.mono}
    if kind == "final":
        return {
            "type": "transcript",
            "text": event.text,
            "start": event.start,
            "end": event.end,
            "mono": event.mono,
        }
    if kind == "barge_in":
        return {"type": "barge_in", "onset": event.onset, "mono": event.mono}
    if kind == "ended":
        message: dict[str, Any] = {"type": "listening", "on": False, "mono": event.mono}
        if event.error:
            message["error"] = event.error
        return message
    return None
