"""Responders: what the assistant answers a user's line with, streamed as text pieces.

A responder yields its reply in pieces of any size as they become available (a
program's stdout, a language model's tokens); `SentenceSplitter` turns that stream
into whole sentences, so the face starts speaking the first sentence while the rest
is still being produced. Replies are marked text: `[joy 60%]` markers pass through
to the synthesizer.
"""

from __future__ import annotations

import re
from abc import ABC, abstractmethod
from collections.abc import Iterable, Iterator
from typing import Any, ClassVar, Generic, cast

import yaml

from mimika.pipeline.api import (
    BuildContext,
    ConfigError,
    ConfigT,
    PluginError,
    Registry,
    StageConfig,
    validate_section,
)


class Responder(ABC, Generic[ConfigT]):
    """One turn at a time: `respond(line)` streams the reply; `close()` ends any child process.
    Generic over its Config as the stages are (pipeline/stages.py)."""

    kind: ClassVar[str] = "responder"
    Config: ClassVar[type[StageConfig]] = StageConfig
    config: ConfigT

    def __init__(self, config: ConfigT | None = None, context: BuildContext | None = None) -> None:
        # a ClassVar cannot name a type variable, so mypy cannot see that Config is ConfigT
        self.config = config if config is not None else cast(ConfigT, self.Config())
        self.context = context or BuildContext()

    @abstractmethod
    def respond(self, line: str) -> Iterator[str]:
        """Pieces of the reply (marked text) as they come; raise StageError when the turn fails."""

    def close(self) -> None:  # most responders hold nothing
        """Release what the responder holds; safe to call twice."""


class EchoResponder(Responder[StageConfig]):
    """Says the user's line back: `program | mimika chat` speaks each line the program prints."""

    def respond(self, line: str) -> Iterator[str]:
        yield line


_SENTENCE_END = re.compile(r"[.!?…]+[\"')\]]*")
_ABBREVIATIONS = frozenset({"mr", "mrs", "ms", "dr", "prof", "st", "vs", "etc", "e.g", "i.e"})
MAX_SENTENCE_CHARS = 400
"""Longest sentence handed on. A reply that streams on with no sentence end (a run-on list, a
model stuck in a loop) is cut at a clause or a word boundary here, so the face starts speaking
and the splitter's buffer stays small; without it nothing is said until the stream ends."""
_CLAUSE_ENDS = ",;:—–"


class SentenceSplitter:
    """Accumulates streamed text and hands out complete sentences.

    A sentence ends at . ! ? or … followed by white space, or at a line break. Text
    inside a `[marker]` or an `<ssml tag>` never ends a sentence, and a backslash
    escape is kept with the character it escapes. One longer than MAX_SENTENCE_CHARS is
    cut at its last clause end (, ; : dash) in its second half, else at its last space.
    """

    def __init__(self) -> None:
        self._buffer = ""

    def feed(self, piece: str) -> list[str]:
        self._buffer += piece
        sentences: list[str] = []
        while True:
            cut = self._first_cut(self._buffer)
            if cut is None:
                break
            sentence, self._buffer = self._buffer[:cut], self._buffer[cut:]
            if sentence.strip():
                sentences.append(sentence.strip())
        return sentences

    def flush(self) -> list[str]:
        rest, self._buffer = self._buffer.strip(), ""
        return [rest] if rest else []

    @staticmethod
    def _first_cut(text: str) -> int | None:
        """Index just after the first complete sentence in `text`, or None."""
        depth_square = depth_angle = 0
        clause = space = 0  # the last cuts a long sentence may take (0: none yet)
        i = 0
        while i < len(text):
            if i >= MAX_SENTENCE_CHARS:
                return clause if clause >= MAX_SENTENCE_CHARS // 2 else space or clause or i
            char = text[i]
            if char == "\\":
                i += 2
                continue
            if char == "[":
                depth_square += 1
            elif char == "]" and depth_square:
                depth_square -= 1
            elif char == "<":
                depth_angle += 1
            elif char == ">" and depth_angle:
                depth_angle -= 1
            elif depth_square == 0 and depth_angle == 0:
                if char == "\n":
                    return i + 1
                if char.isspace() and i > 0:
                    space = i
                    clause = i if text[i - 1] in _CLAUSE_ENDS else clause
                match = _SENTENCE_END.match(text, i) if char in ".!?…" else None
                if match:
                    end = match.end()
                    if end >= len(text):
                        return None  # the next piece may continue it ("3." then "5")
                    if text[end].isspace() and not _is_abbreviation(text, i):
                        return end
                    i = end
                    continue
            i += 1
        return None


def _is_abbreviation(text: str, dot: int) -> bool:
    if text[dot] != ".":
        return False
    word = re.search(r"([A-Za-z.]+)$", text[:dot])
    return word is not None and word.group(1).lower() in _ABBREVIATIONS


def sentences_of(pieces: Iterable[str]) -> Iterator[str]:
    """Whole sentences from a stream of pieces, each as soon as it is complete."""
    splitter = SentenceSplitter()
    for piece in pieces:
        yield from splitter.feed(piece)
    yield from splitter.flush()


def parse_options(items: Iterable[str]) -> dict[str, Any]:
    """`key=value` pairs from the command line; values are read as YAML (5 is an int)."""
    options: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--responder-set {item}: expected KEY=VALUE, e.g. timeout=5")
        try:
            options[key.strip()] = yaml.safe_load(raw) if raw.strip() else ""
        except yaml.YAMLError:
            options[key.strip()] = raw
    return options


def build_responder(
    registry: Registry,
    name: str,
    options: dict[str, Any] | None = None,
    context: BuildContext | None = None,
    where: str | None = None,
) -> Responder:
    """The responder registered as `name`, its options validated (unknown keys are errors);
    `where` names the profile section it came from, for the error messages."""
    try:
        registration = registry.get("responder", name)
    except PluginError as exc:
        raise ConfigError(f"{where + '.use' if where else '--responder'}: {exc}") from None
    factory = registration.factory
    config = validate_section(factory.Config, dict(options or {}), where or f"responder {name}")
    return factory(config, context or BuildContext(registry=registry))
