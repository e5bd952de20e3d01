"""Praat's text-file syntax, which the long and short TextGrid formats share.

Praat reads both formats the same way: it looks only at numbers, "quoted strings"
(a quote inside is doubled) and <flags>, and skips the labels between them
(`xmin =`, `item [1]:`, `intervals: size =`). This tokenizer does that, and keeps
each token's line for error messages.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from mimika.pipeline.api import ConfigError, limit

TOKENS_PER_EVENT = 4
"""An interval is three tokens (xmin, xmax, text); a tier's header a few more."""

_SKIP = r"(?=(?P<skip>(?:[ \t\r\n\f\v=:]+|[A-Za-z_][A-Za-z0-9_?]*|\[[^\]\n]*\]|![^\n]*)*))(?P=skip)"
"""Whitespace, labels (`xmin =`, `intervals:`), `[1]` and `!` comments: what Praat skips.
The lookahead makes the group atomic (a lookahead is never re-entered), so a failed
match costs linear time: without it, "ab ab ab ... @" backtracks exponentially."""
_SKIP_ONLY = re.compile(_SKIP)
_TOKEN = re.compile(
    _SKIP
    + r"""(?:
    (?P<string>"(?:[^"]|"")*")
  | (?P<open>")
  | (?P<flag><[A-Za-z]+>)
  | (?P<number>[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)
  | (?P<end>\Z)
    )""",
    re.VERBOSE,
)


@dataclass(frozen=True)
class Token:
    kind: str
    """"string", "number" or "flag"."""
    value: str
    line: int


def tokenize(text: str, path: Path) -> list[Token]:
    """One regex match per real token (the skipped labels go in the same match)."""
    tokens: list[Token] = []
    line = 1
    pos = 0
    match_at = _TOKEN.match
    cap = TOKENS_PER_EVENT * int(limit("max_events")) + 1024
    while True:
        if len(tokens) > cap:
            raise ConfigError(
                f"{path}:{line}: more than {int(limit('max_events')):,} events' worth of values"
                " (set MIMIKA_MAX_EVENTS to raise the limit)"
            )
        match = match_at(text, pos)
        if match is None:
            skipped = _SKIP_ONLY.match(text, pos)  # matches anywhere, if only the empty string
            stop = skipped.end() if skipped is not None else pos
            line += text.count("\n", pos, stop)
            raise ConfigError(f"{path}:{line}: unexpected character {text[stop]!r}")
        kind = match.lastgroup
        assert kind is not None, "every token alternative is a named group"
        start = match.start(kind)
        line += text.count("\n", pos, start)
        if kind == "end":
            return tokens
        if kind == "open":
            raise ConfigError(f"{path}:{line}: string is not closed (a quote is missing)")
        chunk = match.group(kind)
        if kind == "string":
            tokens.append(Token("string", chunk[1:-1].replace('""', '"'), line))
            line += chunk.count("\n")
        else:
            tokens.append(Token(kind, chunk, line))
        pos = match.end()


class Cursor:
    """Reads tokens in order, saying `file:line: expected ...` when the next one is wrong."""

    def __init__(self, tokens: list[Token], path: Path) -> None:
        self.tokens = tokens
        self.path = path
        self.i = 0

    @property
    def line(self) -> int:
        if self.i < len(self.tokens):
            return self.tokens[self.i].line
        return self.tokens[-1].line if self.tokens else 1

    def where(self) -> str:
        return f"{self.path}:{self.line}"

    def _next(self, kind: str, what: str) -> Token:
        if self.i >= len(self.tokens):
            raise ConfigError(f"{self.where()}: file ends where {what} was expected")
        token = self.tokens[self.i]
        if token.kind != kind:
            shown = token.value if len(token.value) <= 30 else token.value[:27] + "..."
            raise ConfigError(f"{self.path}:{token.line}: expected {what}, found {token.kind} {shown!r}")
        self.i += 1
        return token

    def string(self, what: str) -> str:
        return self._next("string", what).value

    def number(self, what: str) -> float:
        token = self._next("number", what)
        try:
            value = float(token.value)
        except ValueError:  # pragma: no cover - the regex only admits floats
            raise ConfigError(f"{self.path}:{token.line}: {what} is not a number") from None
        if value != value or value in (float("inf"), float("-inf")):
            raise ConfigError(f"{self.path}:{token.line}: {what} is not a finite number")
        return value

    def count(self, what: str) -> int:
        line = self.line
        value = self.number(what)
        if value < 0 or value != int(value):
            raise ConfigError(f"{self.path}:{line}: {what} must be a whole number >= 0, got {value:g}")
        remaining = len(self.tokens) - self.i
        if value > remaining:
            raise ConfigError(f"{self.path}:{line}: {what} is {int(value)}, but the file ends sooner")
        return int(value)

    def flag(self, what: str) -> str:
        return self._next("flag", what).value

    def peek_kind(self) -> str | None:
        return self.tokens[self.i].kind if self.i < len(self.tokens) else None


def quote(text: str) -> str:
    """A Praat string literal."""
    return '"' + text.replace('"', '""') + '"'
