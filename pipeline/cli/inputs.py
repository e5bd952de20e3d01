"""What the commands share: the profile and --set options, and reading the marked text."""

from __future__ import annotations

import json
from pathlib import Path

import click

from ..errors import ConfigError
from ..files import check_regular_file, read_limited
from ..limits import limit
from ..text import MarkedText, TextError, parse_marked_text

profile_option = click.option(
    "--profile", "-p", default="default", show_default=True, help="Profile name or path."
)
set_option = click.option(
    "--set", "overrides", multiple=True, metavar="SECTION.KEY=VALUE", help="Override a key."
)
text_file_option = click.option(
    "--text-file", type=click.Path(path_type=Path), help="Read the marked text from a UTF-8 file."
)


def read_optional_text(text: str | None, text_file: Path | None, name: str = "the text") -> MarkedText | None:
    """The marked text from the argument or the file (read up to max_text_bytes), parsed;
    None when neither is given. Errors name the file, or `name` for the argument."""
    if text is not None and text_file is not None:
        raise ConfigError(f"give {name} or --text-file, not both")
    where = name.removeprefix("the ")
    if text_file is not None:
        where = str(text_file)
        check_regular_file(text_file, "--text-file", devices=True)  # a FIFO's open() would wait
        raw = read_limited(text_file, int(limit("max_text_bytes")), where, "MIMIKA_MAX_TEXT_BYTES")
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ConfigError(f"{text_file}: not UTF-8 text (byte {exc.start})") from None
    if text is None:
        return None
    try:
        return parse_marked_text(text)
    except TextError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def read_text(text: str | None, text_file: Path | None) -> MarkedText:
    """As read_optional_text, for the commands that need something to say."""
    marked = read_optional_text(text, text_file)
    if marked is None:
        raise ConfigError("nothing to say: give TEXT, --text-file or --transcript")
    return marked


def yaml_string(value: object) -> str:
    """`value` as a quoted YAML scalar: --set reads values as YAML, where a file named
    `a: b.tsv` is a mapping and `#x.tsv` nothing (a JSON string is valid YAML)."""
    return json.dumps(str(value))
