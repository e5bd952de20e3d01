"""What the assistant tells its listeners, as plain frozen records.

Times are media seconds on the session timeline (the sink's clock); `clock` is
that clock when the event was raised and `mono` the process's monotonic time
then, so a listener can measure how late it hears of an event.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class UtteranceStarted:
    """The audio clock reached the utterance's first sample."""

    id: int
    text: str
    """The words, markers removed (for captions)."""
    time: float
    clock: float
    mono: float
    latency: float | None = None
    """Seconds from say() to its first audio sample reaching the sink."""
    first_sample_mono: float | None = None
    """Monotonic time its first sample reached the sink (same clock as `mono`)."""


@dataclass(frozen=True)
class WordSpoken:
    """The audio clock reached the start of a word."""

    id: int
    text: str
    time: float
    end: float
    char_start: int
    char_end: int
    """Where the word stands in the utterance's marked text (-1 when unknown)."""
    clock: float
    mono: float


@dataclass(frozen=True)
class EmotionChanged:
    """A marker in the text (id set) or set_emotion() (id None) changed the face's emotion."""

    id: int | None
    name: str
    intensity: float
    time: float
    clock: float
    mono: float


@dataclass(frozen=True)
class UtteranceFinished:
    """Heard to the end (`state` "done"), or "cancelled" (interrupt, cancel), or "failed"."""

    id: int
    state: str
    time: float
    clock: float
    mono: float
    error: str | None = None


@dataclass(frozen=True)
class AssistantFailed:
    """The live driver stopped (a device lost, a synthesizer crash); nothing more will be spoken."""

    message: str
    clock: float
    mono: float


AssistantEvent = UtteranceStarted | WordSpoken | EmotionChanged | UtteranceFinished | AssistantFailed

EVENT_NAMES: dict[type, str] = {
    UtteranceStarted: "started",
    WordSpoken: "word",
    EmotionChanged: "emotion",
    UtteranceFinished: "finished",
    AssistantFailed: "error",
}


def event_to_message(event: AssistantEvent) -> dict[str, Any]:
    """The protocol's JSON object for an event (the server sets `clock` again at send)."""
    message: dict[str, Any] = {"type": EVENT_NAMES[type(event)], **dataclasses.asdict(event)}
    if isinstance(event, AssistantFailed):
        message["code"] = "driver_failed"
    return {k: v for k, v in message.items() if v is not None or k == "id"}
