"""Reading and checking a batch manifest before any work starts.

A manifest is JSON Lines (one object a line) or CSV (a header row, then one item a
row). Every line is checked here, structure only: known keys, one source per item, a
usable id, well-formed `set` and `export`. Whether a text parses or a file can be read
is the item's own business at run time (recorded, and the batch goes on); a typo in the
manifest itself is found now, with its file and line, so it does not surface after an
hour of rendering.
"""

from __future__ import annotations

import csv
import io
import json
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mimika.pipeline.api import ConfigError, did_you_mean, limit, read_limited

SOURCES: tuple[str, ...] = ("text", "text_file", "transcript", "audio")
"""What an item is made from: marked text inline or in a file, a transcription (with its WAV),
or a recording (with the text it says, or none: then its phones are recognized)."""
OPTIONAL: tuple[str, ...] = ("profile", "set", "export")
KEYS: tuple[str, ...] = ("id", *SOURCES, *OPTIONAL)
ID_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,127}")
"""Ids become file names: letters, digits, '.', '_' and '-', 128 at most, no leading dot."""
EXPORT_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9.]{0,31}")
SHOWN_ERRORS = 5
"""Bad lines named in the error besides the first (the rest are counted)."""


@dataclass(frozen=True)
class Item:
    """One line of the manifest, checked; file paths are still as written (see `resolve`)."""

    id: str
    line: int
    text: str | None = None
    text_file: str | None = None
    transcript: str | None = None
    audio: str | None = None
    profile: str | None = None
    overrides: tuple[str, ...] = ()
    exports: tuple[str, ...] = ()

    @property
    def kind(self) -> str:
        """Which source the item renders from: 'transcript' (replayed, with its audio),
        'audio' (a recording, aligned with its text if it has one), 'text' or 'text_file'."""
        if self.transcript is not None:
            return "transcript"
        if self.audio is not None:
            return "audio"
        return "text" if self.text is not None else "text_file"


@dataclass
class Manifest:
    path: Path
    items: list[Item] = field(default_factory=list)

    @property
    def folder(self) -> Path:
        """Relative paths in the manifest are read from the manifest's own folder."""
        return self.path.resolve().parent


class LineError(ValueError):
    """One bad line: the message, without the file and line (the reader adds them)."""


def read_manifest(path: Path) -> Manifest:
    """Every item of `path`, or one ConfigError naming the first bad line (and counting the rest)."""
    raw = read_limited(path, int(limit("max_file_bytes")), str(path))
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    rows = _csv_rows(text) if _is_csv(path, text) else _jsonl_rows(text)
    manifest = Manifest(Path(path))
    errors: list[tuple[int, str]] = []
    seen: dict[str, int] = {}
    for line, row in rows:
        try:
            if isinstance(row, LineError):
                raise row
            item = check_row(row, line)
            clash = seen.get(item.id.casefold())
            if clash is not None:
                raise LineError(f"id: '{item.id}' is already the id of line {clash}")
            seen[item.id.casefold()] = line
            manifest.items.append(item)
        except LineError as exc:
            errors.append((line, str(exc)))
    if errors:
        raise ConfigError(_describe_errors(path, errors))
    if not manifest.items:
        raise ConfigError(f"{path}: no items (expected one JSON object or CSV row per item)")
    return manifest


def _describe_errors(path: Path, errors: list[tuple[int, str]]) -> str:
    line, message = errors[0]
    text = f"{path}:{line}: {message}"
    rest = [str(n) for n, _ in errors[1 : 1 + SHOWN_ERRORS]]
    if rest:
        more = len(errors) - 1 - len(rest)
        text += f" (bad lines too: {', '.join(rest)}{f' and {more} more' if more else ''})"
    return text


def _is_csv(path: Path, text: str) -> bool:
    suffix = path.suffix.lower()
    if suffix == ".csv":
        return True
    if suffix in (".jsonl", ".ndjson", ".json"):
        return False
    first = next((line.strip() for line in text.splitlines() if line.strip()), "")
    return not first.startswith("{")


def _jsonl_rows(text: str) -> Iterator[tuple[int, dict[str, Any] | LineError]]:
    for number, line in enumerate(io.StringIO(text), start=1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError as exc:
            yield number, LineError(f"not JSON ({exc.msg} at column {exc.colno})")
            continue
        except RecursionError:
            yield number, LineError("JSON nested too deeply")
            continue
        if not isinstance(row, dict):
            yield number, LineError(f"expected a JSON object, got {type(row).__name__}")
            continue
        yield number, row


def _csv_rows(text: str) -> Iterator[tuple[int, dict[str, Any] | LineError]]:
    """CSV rows as dicts, each with the line it starts on; empty cells are absent keys. In CSV
    `set` and `export` hold several values separated by ';'."""
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        header = next(reader)
    except (StopIteration, csv.Error):
        return
    header = [name.strip() for name in header]
    for column, name in enumerate(header, start=1):
        if name not in KEYS:
            yield 1, LineError(f"column {column}: unknown column '{name}'{did_you_mean(name, KEYS)}")
            return
    if "id" not in header:
        yield 1, LineError("the header has no 'id' column")
        return
    start = reader.line_num + 1
    while True:
        try:
            cells = next(reader)
        except StopIteration:
            return
        except csv.Error as exc:
            yield start, LineError(f"bad CSV ({exc})")
            return
        line, start = start, reader.line_num + 1
        if not any(cell.strip() for cell in cells):
            continue
        if len(cells) > len(header):
            yield line, LineError(f"{len(cells)} cells but the header names {len(header)} columns")
            continue
        row: dict[str, Any] = {}
        for name, cell in zip(header, cells, strict=False):
            if cell.strip():
                row[name] = (
                    [p.strip() for p in cell.split(";") if p.strip()] if name in OPTIONAL[1:] else cell
                )
        yield line, row


def check_row(row: dict[str, Any], line: int) -> Item:
    """`row` as an Item, or a LineError naming the key that is wrong."""
    for key in row:
        if key not in KEYS:
            raise LineError(f"{key}: unknown key{did_you_mean(str(key), KEYS)}")
    if "id" not in row:
        raise LineError("id: required key is missing")
    ident = row["id"]
    if not isinstance(ident, str) or not ID_PATTERN.fullmatch(ident) or ident.endswith("."):
        raise LineError(
            f"id: {ident!r} cannot name a file (use up to 128 letters, digits, '.', '_', '-', "
            "not starting with '.' or ending with it)"
        )
    for key in (*SOURCES, "profile"):
        if key in row and (not isinstance(row[key], str) or not row[key].strip()):
            raise LineError(f"{key}: must be a non-empty string")
    given = [key for key in ("text", "text_file", "transcript") if key in row]
    if len(given) > 1:
        raise LineError(f"give one of text, text_file, transcript, not {' and '.join(given)}")
    if not given and "audio" not in row:
        raise LineError("nothing to render: give text, text_file, transcript or audio")
    return Item(
        id=ident,
        line=line,
        text=row.get("text"),
        text_file=row.get("text_file"),
        transcript=row.get("transcript"),
        audio=row.get("audio"),
        profile=row.get("profile"),
        overrides=_overrides(row.get("set")),
        exports=_exports(row.get("export")),
    )


def _overrides(value: Any) -> tuple[str, ...]:
    """`set` as --set strings: a list of "section.key=value", or a mapping {"section.key": value}."""
    if value is None:
        return ()
    if isinstance(value, dict):
        pairs = []
        for key, raw in value.items():
            shown = raw if isinstance(raw, str) else json.dumps(raw)
            pairs.append(f"{key}={shown}")
        value = pairs
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise LineError('set: expected a list of "section.key=value" strings or a mapping')
    for entry in value:
        key, sep, _ = entry.partition("=")
        if not sep or len(key.split(".")) < 2 or not all(key.split(".")):
            raise LineError(f"set: {entry!r}: expected section.key=value, e.g. renderer.fps=60")
    return tuple(value)


def _exports(value: Any) -> tuple[str, ...]:
    """`export` as extensions without the dot ("json", "TextGrid", "csv"): files beside the video."""
    if value is None:
        return ()
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise LineError('export: expected an extension or a list of them, e.g. ["json", "TextGrid"]')
    cleaned = tuple(v.strip().removeprefix(".") for v in value)
    for given, ext in zip(value, cleaned, strict=True):
        if not EXPORT_PATTERN.fullmatch(ext):
            raise LineError(f"export: {given!r} is not a file extension")
    if len({e.lower() for e in cleaned}) != len(cleaned):
        raise LineError("export: the same extension twice")
    return cleaned
