"""The `rules` responder: a small YAML file of patterns and replies, for an assistant with no network.

```yaml
rules:
  - match: "\\b(hello|hi|hey)\\b"          # a regular expression, case-insensitive
    reply: "[joy 60%] Hello! Nice to see you."
  - match: "my name is (?P<name>\\w+)"
    reply: ["Pleased to meet you, {name}.", "Hello {name}!"]   # taken in turn
fallback: "[neutral] I did not catch that."
```
The first rule whose pattern is found in the line answers. A reply may use the
pattern's named groups as `{name}`; a list of replies is used round-robin, so the
same question does not always get the same words. Every reply is checked as marked
text when the file is read, so a bad marker is reported with the file and rule.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from mimika.pipeline.api import BuildContext, ConfigError, StageConfig, TextError, parse_marked_text

from .responders import Responder

DEMO_RULES = Path(__file__).resolve().parent / "demo_rules.yaml"


@dataclass
class Rule:
    pattern: re.Pattern[str]
    replies: list[str]
    turn: int = field(default=0)

    def next_reply(self) -> str:
        reply = self.replies[self.turn % len(self.replies)]
        self.turn += 1
        return reply


class RulesResponder(Responder["RulesResponder.Config"]):
    class Config(StageConfig):
        path: str | None = None
        """The rules file; default: the demo rules shipped with the plugin."""

    def __init__(
        self, config: RulesResponder.Config | None = None, context: BuildContext | None = None
    ) -> None:
        super().__init__(config, context)
        cfg = self.config
        self.path = self.context.resolve(cfg.path) if cfg.path else DEMO_RULES
        self.rules, self.fallback = load_rules(self.path)

    def respond(self, line: str) -> Iterator[str]:
        for rule in self.rules:
            match = rule.pattern.search(line)
            if match:
                groups = {k: v or "" for k, v in match.groupdict().items()}
                yield _fill(rule.next_reply(), groups)
                return
        if self.fallback.replies:
            yield self.fallback.next_reply()


class _Groups(dict):
    def __missing__(self, key: str) -> str:
        return ""


def _fill(reply: str, groups: dict[str, str]) -> str:
    """Put named groups in; the user's words are escaped so they cannot add markers or tags."""
    safe = {k: re.sub(r"([\[\]<\\])", r"\\\1", v) for k, v in groups.items()}
    return reply.format_map(_Groups(safe))


def load_rules(path: Path) -> tuple[list[Rule], Rule]:
    """Read and check a rules file; every mistake is one line naming the file and the rule."""
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{path}: rules file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read rules ({exc})") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{path}:{mark.line + 1}" if mark else str(path)
        raise ConfigError(f"{where}: invalid YAML ({getattr(exc, 'problem', None) or exc})") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: a rules file is a mapping with 'rules' (and optionally 'fallback')")
    unknown = set(data) - {"rules", "fallback", "description"}
    if unknown:
        first = sorted(unknown)[0]
        raise ConfigError(f"{path}: {first}: unknown key (expected rules, fallback, description)")
    raw_rules = data.get("rules") or []
    if not isinstance(raw_rules, list):
        raise ConfigError(f"{path}: rules: must be a list of {{match: ..., reply: ...}}")
    rules = [_rule(path, f"rules[{i}]", item) for i, item in enumerate(raw_rules)]
    fallback_raw = data.get("fallback")
    fallback_replies = _replies(path, "fallback", fallback_raw) if fallback_raw is not None else []
    fallback = Rule(re.compile(""), fallback_replies)
    return rules, fallback


def _rule(path: Path, where: str, item: object) -> Rule:
    if not isinstance(item, dict) or set(item) != {"match", "reply"}:
        raise ConfigError(f"{path}: {where}: each rule is a mapping with exactly 'match' and 'reply'")
    pattern = item["match"]
    if not isinstance(pattern, str) or not pattern:
        raise ConfigError(f"{path}: {where}.match: must be a non-empty regular expression")
    try:
        compiled = re.compile(pattern, re.IGNORECASE)
    except re.error as exc:
        raise ConfigError(f"{path}: {where}.match: not a valid regular expression ({exc})") from None
    replies = _replies(path, f"{where}.reply", item["reply"])
    for reply in replies:
        for name in re.findall(r"(?<!\{)\{(\w+)\}", reply):
            if name not in compiled.groupindex:
                raise ConfigError(f"{path}: {where}.reply: {{{name}}} is not a named group of the pattern")
    return Rule(compiled, replies)


def _replies(path: Path, where: str, value: object) -> list[str]:
    replies = [value] if isinstance(value, str) else value
    if (
        not isinstance(replies, list)
        or not all(isinstance(r, str) and r.strip() for r in replies)
        or not replies
    ):
        raise ConfigError(f"{path}: {where}: must be a reply or a list of replies (non-empty text)")
    for reply in replies:
        try:
            filled = reply.format_map(_Groups())
        except (ValueError, IndexError, KeyError) as exc:
            hint = "write {{ for a brace"
            raise ConfigError(f"{path}: {where}: {reply!r}: bad {{group}} ({exc}; {hint})") from None
        try:
            parse_marked_text(filled)
        except TextError as exc:
            raise ConfigError(f"{path}: {where}: {reply!r}: {exc}") from None
    return replies
