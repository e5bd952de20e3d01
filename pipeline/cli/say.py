"""`mimika say`: speak marked text live, in a window with sound (profile `say`)."""

from __future__ import annotations

import logging

import click

from .inputs import read_text, set_option, text_file_option

log = logging.getLogger("mimika")

TAIL = 0.3
"""Seconds the face keeps going after the last sound, so it settles before the window closes."""


@click.command("say")
@click.argument("text", required=False)
@text_file_option
@click.option("--profile", "-p", default="say", show_default=True, help="Profile name or path.")
@set_option
def say(text, text_file, profile, overrides):
    """Speak TEXT live: a window with sound (the `say` profile), or headless with `renderer.use: null`."""
    from ..live import LiveDriver
    from ..runner import build_pipeline

    marked = read_text(text, text_file)
    pipeline = build_pipeline(profile, list(overrides))
    try:
        driver = LiveDriver.from_pipeline(pipeline)
        handle = driver.say(marked)

        def finished() -> bool:
            end = handle.end
            return handle.done() and (end is None or driver.sink.clock.now() >= end + TAIL)

        driver.run(until=finished)
        if driver.interrupted_by_user:
            raise KeyboardInterrupt
        if handle.error is not None:
            raise handle.error
        if handle.state != "done":
            click.echo("mimika: the window was closed before the end", err=True)
        duration = (handle.end or 0.0) - (handle.start or 0.0)
        log.info(
            "spoke %.2f s; %d frames, compensation %.1f ms, %d underruns",
            duration, driver.frames, 1e3 * driver.compensation, driver.underruns,
        )  # fmt: skip
        if driver.underruns:
            click.echo(f"mimika: {driver.underruns} audio underruns", err=True)
    finally:
        pipeline.close()
