"""`mimika batch`: a manifest of clips rendered by a local process pool or on a Ray cluster.
See docs/batch.md."""

from __future__ import annotations

from mimika.pipeline.api import hookimpl


@hookimpl
def mimika_commands(cli) -> None:
    from mimika.pipeline.api import LazyCommand

    cli.add_command(
        LazyCommand(
            "batch",
            "mimika.plugins.batch.command:batch",
            "Render every item of MANIFEST (JSON Lines or CSV) into OUTDIR; see docs/batch.md.",
        )
    )
