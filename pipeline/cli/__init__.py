"""The `mimika` command line: the group, the offline commands, `say`, and the shared input readers."""

from .group import cli, main

__all__ = ["cli", "main"]
