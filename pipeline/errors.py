"""Errors that are the user's to fix: the CLI prints them on one line, no traceback."""

from __future__ import annotations


class MimikaError(Exception):
    """A user-facing failure; `exit_code` 2 means bad input or configuration."""

    exit_code = 1


class ConfigError(MimikaError):
    """A profile, option, plugin name or input file that cannot be used as written."""

    exit_code = 2


class PluginError(ConfigError):
    """A plugin that cannot be loaded or that clashes with another."""


class StageError(MimikaError):
    """A stage that failed while running (a device lost, an encoder that refused)."""


def one_line(message: str) -> str:
    """`message` as the CLI prints it: control characters (a newline inside a key the user
    wrote, a terminal escape sequence) are shown escaped, so the error stays on one line and
    a received file cannot drive the terminal."""
    return "".join(ch if ch.isprintable() else repr(ch)[1:-1] for ch in message)
