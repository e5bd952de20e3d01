"""`mimika batch`: a manifest of clips rendered by a local process pool or on a Ray cluster.
See docs/batch.md."""

from __future__ import annotations

from pipeline.hookspecs import hookimpl


@hookimpl
def mimika_commands(cli) -> None:
    from .command import batch

    if "batch" not in getattr(cli, "commands", {}):
        cli.add_command(batch)
