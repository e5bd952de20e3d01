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
