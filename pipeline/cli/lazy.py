"""Commands whose module loads only when they run, so `mimika --help` imports no numpy,
OpenGL or audio. A plugin's `mimika_commands` hook adds one per command:

    cli.add_command(LazyCommand("align", "mimika.plugins.align.command:align_command",
                                "Lip sync from a recording (any common format)."))

`short_help` is what the group's listing shows without importing anything; a test checks it
against the real command's own docstring so the two cannot drift.
"""

from __future__ import annotations

import importlib
from typing import Any

import click


class LazyCommand(click.Command):
    """A stand-in that imports `target` ("module:attribute") the first time it is used."""

    def __init__(self, name: str, target: str, short_help: str) -> None:
        super().__init__(name, short_help=short_help, add_help_option=False)
        self.target = target
        self._loaded: click.Command | None = None

    def load(self) -> click.Command:
        if self._loaded is None:
            module, _, attribute = self.target.partition(":")
            command = getattr(importlib.import_module(module), attribute)
            if not isinstance(command, click.Command):
                raise TypeError(f"{self.target} is not a click command")
            self._loaded = command
        return self._loaded

    def make_context(
        self, info_name: str | None, args: list[str], parent: click.Context | None = None, **extra: Any
    ) -> click.Context:
        # the context, and so the parsing, help and invocation, are the real command's
        return self.load().make_context(info_name, args, parent=parent, **extra)
