"""How much a received file, text or message may ask of the machine, in one place.

Every reader checks these before it allocates anything sized by the input, so a
three-line file that claims a day of audio is refused in one line instead of taking
the memory. The defaults are generous for real use; each can be changed with an
environment variable, `MIMIKA_` plus the field's name in capitals (for example
`MIMIKA_MAX_MEDIA_SECONDS=7200`). docs/limits.md lists them.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from typing import Any

from .errors import ConfigError

ENV_PREFIX = "MIMIKA_"


@dataclass(frozen=True)
class Limits:
    """The ceilings; read the current ones with `limits()`, which applies the environment."""

    max_media_seconds: float = 3600.0
    """Longest media a transcript, WAV or export may span (seconds)."""
    max_utterance_seconds: float = 120.0
    """Longest single utterance the live driver and the server will speak (seconds)."""
    max_text_bytes: int = 1024 * 1024
    """Largest marked text read from a file or argument (UTF-8 bytes)."""
    max_file_bytes: int = 32 * 1024 * 1024
    """Largest transcript or interop file read (bytes; WAVs are bounded by duration)."""
    max_profile_bytes: int = 256 * 1024
    """Largest YAML profile (bytes): PyYAML reads about 100 KB/s, and a profile is a few hundred bytes."""
    max_events: int = 250_000
    """Most events (phonemes, words, visemes, ...) one file may hold (an hour of speech is ~150,000)."""
    max_queue_depth: int = 16
    """Most utterances waiting in the server's queue."""
    max_message_bytes: int = 16 * 1024
    """Largest WebSocket message the server accepts (bytes)."""
    max_nesting: int = 100
    """Deepest nesting of mappings and lists in a YAML profile or a --set value."""


FIELDS = {item.name: item for item in dataclasses.fields(Limits)}


def limits() -> Limits:
    """The defaults with any `MIMIKA_MAX_*` environment variable applied (read on every call,
    so a test or a wrapper script can change one without a restart)."""
    values: dict[str, Any] = {name: limit(name) for name in FIELDS}  # each parsed as its field's type
    return Limits(**values)


def limit(name: str) -> int | float:
    """One limit, its environment variable applied: cheap enough for a reader's inner loop."""
    item = FIELDS[name]
    raw = os.environ.get(ENV_PREFIX + name.upper())
    if raw is None or not raw.strip():
        default = item.default
        assert isinstance(default, (int, float)), f"{name} has a numeric default"
        return default
    return _parse(name, raw, item.type)


def _parse(name: str, raw: str, kind: object) -> int | float:
    """A positive number from an environment variable, or a one-line error naming it."""
    env = ENV_PREFIX + name.upper()
    try:
        value: int | float = int(raw) if kind in (int, "int") else float(raw)
    except ValueError:
        raise ConfigError(f"{env}={raw!r}: expected a number") from None
    if not math.isfinite(value) or value <= 0:
        raise ConfigError(f"{env}={raw!r}: must be a positive finite number")
    return value


def check_media_seconds(seconds: float, where: str, what: str = "media") -> None:
    """Refuse a time past `max_media_seconds` (or not finite) before anything is sized by it."""
    cap = limit("max_media_seconds")
    if not math.isfinite(seconds) or seconds > cap:
        raise ConfigError(
            f"{where}: {what} ({_seconds(seconds)}) is past the media limit of {cap:g} s"
            f" (set {ENV_PREFIX}MAX_MEDIA_SECONDS to raise it)"
        )


def check_events(count: int, where: str) -> None:
    """Refuse a file holding more events than `max_events`."""
    cap = limit("max_events")
    if count > cap:
        raise ConfigError(
            f"{where}: more than {cap:,} events (set {ENV_PREFIX}MAX_EVENTS to raise the limit)"
        )


def check_file_size(size: int, where: str) -> None:
    """Refuse a file larger than `max_file_bytes` before reading it."""
    cap = limit("max_file_bytes")
    if size > cap:
        raise ConfigError(
            f"{where}: file is {size:,} bytes; the limit is {cap:,}"
            f" (set {ENV_PREFIX}MAX_FILE_BYTES to raise it)"
        )


def _seconds(value: float) -> str:
    return f"{value:g} s" if math.isfinite(value) else f"{value} s"
