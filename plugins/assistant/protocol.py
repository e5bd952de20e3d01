"""The JSON message protocol of `mimika serve` (docs/protocol.md is the reference).

Every message is one JSON object in one WebSocket text frame, with a `type`.
Parsing is strict and total: anything a client sends either becomes one of the
message classes below or a `ProtocolError` with a stable `code`, which the server
sends back as an `error` event; nothing a client sends can stop the server.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any

from mimika.pipeline.api import (
    Break,
    MarkedText,
    TextError,
    canonical_emotion,
    check_text,
    known_emotion_names,
    limit,
    parse_marked_text,
)

PROTOCOL_VERSION = 1


@dataclass(frozen=True)
class Limits:
    """The server's limits; the defaults come from pipeline/limits.py (and its MIMIKA_MAX_*
    environment variables), read when the server is set up."""

    max_message_bytes: int = field(default_factory=lambda: int(limit("max_message_bytes")))
    """Larger messages get a `too_large` error (the connection stays open)."""
    max_frame_bytes: int = 1024 * 1024
    """Larger frames are refused by the WebSocket layer itself: the connection closes (1009)."""
    max_queue: int = field(default_factory=lambda: int(limit("max_queue_depth")))
    """Utterances waiting to be spoken, all clients together; more get `queue_full`."""
    max_text_chars: int = 4000
    max_utterance_seconds: float = field(default_factory=lambda: float(limit("max_utterance_seconds")))
    """A `say` whose breaks alone add up to more is refused (`bad_text`); the live driver
    cuts any utterance off at this length."""


class ProtocolError(ValueError):
    def __init__(self, code: str, message: str, ref: Any = None) -> None:
        super().__init__(message)
        self.code = code
        self.message = message
        self.ref = ref


@dataclass(frozen=True)
class Say:
    text: str
    ref: Any = None


@dataclass(frozen=True)
class Interrupt:
    ref: Any = None


@dataclass(frozen=True)
class Cancel:
    id: int
    ref: Any = None


@dataclass(frozen=True)
class SetEmotion:
    name: str
    intensity: float
    ref: Any = None


@dataclass(frozen=True)
class Ping:
    ref: Any = None


@dataclass(frozen=True)
class Chat:
    """The user's own words, for the server's responder to answer (plain text, not marked)."""

    text: str
    ref: Any = None


@dataclass(frozen=True)
class Voice:
    """Speak the utterances to come in another of the synthesizer's voices (`ready` lists them)."""

    name: str
    ref: Any = None


@dataclass(frozen=True)
class Watch:
    """A web page (`serve --web`) asks for the face's frames and audio as binary frames."""

    ref: Any = None


@dataclass(frozen=True)
class Listen:
    """Turn the microphone on (`on`, the default) or off: heard words are chat turns.
    `source` "server": the server's own; "page": this client's, sent as binary frames
    (page_mic.py)."""

    on: bool = True
    ref: Any = None
    source: str = "server"


ClientMessage = Say | Interrupt | Cancel | SetEmotion | Ping | Chat | Watch | Listen | Voice
_FIELDS: dict[str, set[str]] = {
    "say": {"text"},
    "interrupt": set(),
    "cancel": {"id"},
    "emotion": {"name", "intensity"},
    "ping": set(),
    "chat": {"text"},
    "watch": set(),
    "voice": {"name"},
    "listen": {"on", "source"},
}


def parse_message(raw: str | bytes, limits: Limits) -> ClientMessage:
    """One client frame to a message, or ProtocolError (code, message, the client's `ref`)."""
    if isinstance(raw, bytes):
        raise ProtocolError("binary", "binary frames are not part of the protocol; send JSON text")
    size = len(raw.encode("utf-8", errors="surrogatepass"))
    if size > limits.max_message_bytes:
        raise ProtocolError(
            "too_large", f"message is {size:,} bytes; the limit is {limits.max_message_bytes:,}"
        )
    try:
        data = json.loads(raw)
    except (ValueError, RecursionError) as exc:
        raise ProtocolError("not_json", f"not JSON ({str(exc).splitlines()[0][:120]})") from None
    if not isinstance(data, dict):
        raise ProtocolError("not_object", f"a message is a JSON object with a 'type', not {_json_kind(data)}")
    ref = data.get("ref")
    if ref is not None and not (isinstance(ref, (str, int)) and not isinstance(ref, bool)):
        raise ProtocolError("bad_field", "ref: must be a string or an integer")
    kind = data.get("type")
    if not isinstance(kind, str) or kind not in _FIELDS:
        known = ", ".join(_FIELDS)
        if kind is None:
            what = "missing"
        elif isinstance(kind, str):
            what = f"{kind[:40]!r} is not a message type"
        else:
            what = f"must be a string, not {_json_kind(kind)}"
        raise ProtocolError("bad_type", f"type: {what} (known: {known})", ref)
    unknown = set(data) - _FIELDS[kind] - {"type", "ref"}
    if unknown:
        raise ProtocolError("bad_field", f"{kind}: unknown field '{sorted(unknown)[0]}'", ref)
    if kind == "say":
        return Say(_text(data, limits, ref), ref)
    if kind == "interrupt":
        return Interrupt(ref)
    if kind == "ping":
        return Ping(ref)
    if kind == "watch":
        return Watch(ref)
    if kind == "voice":
        name = data.get("name")
        if not isinstance(name, str) or not name.strip() or len(name) > 100:
            raise ProtocolError("bad_field", "voice: name: required, a voice as `ready` lists them", ref)
        return Voice(name.strip(), ref)
    if kind == "listen":
        on = data.get("on", True)
        if not isinstance(on, bool):
            raise ProtocolError("bad_field", "listen: on: must be true or false", ref)
        source = data.get("source", "server")
        if source not in ("server", "page"):
            raise ProtocolError(
                "bad_field", f'listen: source: {_shown(source)} is not "server" or "page"', ref
            )
        return Listen(on, ref, source)
    if kind == "chat":
        text = data.get("text")
        if not isinstance(text, str) or not text.strip():
            raise ProtocolError("bad_field", "chat: text: required, the user's words", ref)
        if len(text) > limits.max_text_chars:
            message = f"chat: text is {len(text):,} characters; the limit is {limits.max_text_chars:,}"
            raise ProtocolError("too_large", message, ref)
        try:
            check_text(text)  # a NUL would cut a program's input short, a surrogate fail late
        except TextError as exc:
            raise ProtocolError("bad_text", f"chat: text: {exc}", ref) from None
        return Chat(text, ref)
    if kind == "cancel":
        ident = data.get("id")
        if not isinstance(ident, int) or isinstance(ident, bool) or ident < 0:
            raise ProtocolError("bad_field", "cancel: id: must be the utterance id from `queued`", ref)
        return Cancel(ident, ref)
    return _emotion(data, ref)


def _text(data: dict[str, Any], limits: Limits, ref: Any) -> str:
    text = data.get("text")
    if not isinstance(text, str):
        raise ProtocolError("bad_field", "say: text: required, a string of marked text", ref)
    if len(text) > limits.max_text_chars:
        raise ProtocolError(
            "too_large", f"say: text is {len(text):,} characters; the limit is {limits.max_text_chars:,}", ref
        )
    try:
        marked = parse_marked_text(text)
    except TextError as exc:
        raise ProtocolError("bad_text", f"say: text: {exc}", ref) from None
    if not marked.text.strip():
        raise ProtocolError("bad_text", "say: text: nothing to say (no words)", ref)
    pauses = break_seconds(marked)
    if pauses > limits.max_utterance_seconds:
        message = (
            f"say: text: its breaks add up to {pauses:g} s; an utterance may last at most "
            f"{limits.max_utterance_seconds:g} s (MIMIKA_MAX_UTTERANCE_SECONDS)"
        )
        raise ProtocolError("bad_text", message, ref)
    return text


def break_seconds(marked: MarkedText) -> float:
    """The silence a text's <break> tags ask for, which is known before synthesis."""
    return sum(m.seconds for m in marked.markers if isinstance(m, Break))


def _emotion(data: dict[str, Any], ref: Any) -> SetEmotion:
    name = data.get("name")
    emotion = canonical_emotion(name) if isinstance(name, str) else None
    if emotion is None:
        known = ", ".join(known_emotion_names())
        raise ProtocolError(
            "bad_field", f"emotion: name: {_shown(name)} is not an emotion (known: {known})", ref
        )
    intensity = data.get("intensity", 1.0)
    if (
        not isinstance(intensity, (int, float))
        or isinstance(intensity, bool)
        or not (-2.0 <= intensity <= 2.0)  # before math: an integer of 400 digits overflows a float
        or not math.isfinite(intensity)
        or not 0.0 <= intensity <= 1.0
    ):
        message = f"emotion: intensity: must be a number from 0 to 1 (got {_shown(intensity)})"
        raise ProtocolError("bad_field", message, ref)
    return SetEmotion(emotion, float(intensity), ref)


def _shown(value: Any) -> str:
    """A client's value in a message, cut short: an error must not echo 16 KiB back."""
    text = repr(value)
    return text if len(text) <= 60 else f"{text[:57]}..."


def _json_kind(value: Any) -> str:
    return {list: "an array", dict: "an object", str: "a string", bool: "a boolean", type(None): "null"}.get(
        type(value), "a number"
    )


def encode(event: dict[str, Any]) -> str:
    """Server events as compact JSON; times rounded to the microsecond."""
    return json.dumps({k: round(v, 6) if isinstance(v, float) else v for k, v in event.items()})


def error_event(code: str, message: str, ref: Any = None) -> dict[str, Any]:
    event: dict[str, Any] = {"type": "error", "code": code, "message": message}
    if ref is not None:
        event["ref"] = ref
    return event


def with_ref(event: dict[str, Any], ref: Any) -> dict[str, Any]:
    """`event` answering the message whose `ref` it carries back (none: as it is)."""
    if ref is not None:
        event["ref"] = ref
    return event
