"""The `chat` and `serve` commands, added to `mimika` through the mimika_commands hook."""

from __future__ import annotations

import asyncio
import signal
import sys
import threading
from pathlib import Path
from typing import Any

import click

from pipeline.errors import ConfigError, StageError
from pipeline.plugins import load_registry
from pipeline.stages import BuildContext

from .protocol import Limits
from .responders import build_responder, parse_options


def add_commands(cli: Any) -> None:
    cli.add_command(chat)
    cli.add_command(serve)


def _assistant(profile: str, overrides: tuple[str, ...], registry: Any) -> Any:
    from .assistant import Assistant

    return Assistant.from_profile(profile, overrides, registry)


@click.command()
@click.option("--profile", "-p", default="assistant", show_default=True, help="Profile name or path.")
@click.option(
    "--set", "overrides", multiple=True, metavar="SECTION.KEY=VALUE", help="Override a profile key."
)
@click.option(
    "--responder", "-r", default="echo", show_default=True, help="Who answers: echo, rules, command ..."
)
@click.option("--rules", "rules_path", type=click.Path(path_type=Path), help="Rules file (implies -r rules).")
@click.option("--command", "command", metavar="'PROGRAM ARGS'", help="Program per turn (implies -r command).")
@click.option("--timeout", type=float, help="Seconds a command turn may take (default 30).")
@click.option(
    "--responder-set", "responder_options", multiple=True, metavar="KEY=VALUE", help="Responder option."
)
@click.option(
    "--queue/--barge-in", "queue_lines", default=False, help="At a terminal: queue new lines, or interrupt."
)
def chat(profile, overrides, responder, rules_path, command, timeout, responder_options, queue_lines):
    """Type a line; the face speaks the reply, sentence by sentence.

    Piped input (`program | mimika chat`) is spoken line by line as it arrives,
    and the command ends when the last line has been heard.
    """
    from .chat import Chat

    options = parse_options(responder_options)
    if rules_path is not None:
        responder, options["path"] = _implied(responder, "rules", "--rules"), str(rules_path)
    if command is not None:
        responder, options["command"] = _implied(responder, "command", "--command"), command
    if timeout is not None:
        if responder != "command":
            raise ConfigError("--timeout goes with the command responder (--command)")
        options["timeout"] = timeout
    registry = load_registry()
    answerer = build_responder(registry, responder, options, BuildContext(registry=registry))
    try:
        assistant = _assistant(profile, overrides, registry)
    except BaseException:
        answerer.close()
        raise
    session = Chat(assistant, answerer, barge_in=not queue_lines)
    session.run()
    if session.failed:  # the driver stopped (run() normally raises it already)
        raise StageError(session.failed)


def _implied(current: str, wanted: str, option: str) -> str:
    if current not in ("echo", wanted):
        raise ConfigError(f"{option} goes with --responder {wanted}, not --responder {current}")
    return wanted


@click.command()
@click.option("--profile", "-p", default="assistant", show_default=True, help="Profile name or path.")
@click.option(
    "--set", "overrides", multiple=True, metavar="SECTION.KEY=VALUE", help="Override a profile key."
)
@click.option("--host", default="127.0.0.1", show_default=True, help="Address to listen on.")
@click.option(
    "--port", default=8765, show_default=True, type=click.IntRange(0, 65535), help="0 picks a free one."
)
@click.option(
    "--token", envvar="MIMIKA_TOKEN", help="Clients must send it; required off loopback [MIMIKA_TOKEN]."
)
@click.option(
    "--max-message-bytes",
    default=Limits.max_message_bytes,
    show_default=True,
    type=click.IntRange(64),
    help="Larger messages get an error back.",
)
@click.option(
    "--max-queue",
    default=Limits.max_queue,
    show_default=True,
    type=click.IntRange(1),
    help="Utterances waiting at once, all clients together.",
)
def serve(profile, overrides, host, port, token, max_message_bytes, max_queue):
    """Drive the face over a WebSocket: JSON messages say, interrupt, emotion (docs/protocol.md)."""
    from .server import AssistantServer, ServerOptions, check_binding

    check_binding(host, token)  # before building anything: a refused binding costs nothing
    limits = Limits(max_message_bytes=max_message_bytes, max_queue=max_queue)
    assistant = _assistant(profile, overrides, load_registry())
    try:
        assistant.open()  # the sink is ready before the first client can connect
    except BaseException:
        assistant.close()
        raise
    server = AssistantServer(assistant, ServerOptions(host, port, token, limits))
    bound = threading.Event()
    failure: list[BaseException] = []

    def announce(url: str) -> None:
        click.echo(f"mimika serve: listening on {url} (profile {profile})", err=True)
        bound.set()

    def serve_in_thread() -> None:
        try:
            asyncio.run(server.run(ready=announce))
        except BaseException as exc:
            failure.append(exc)
        finally:
            bound.set()
            assistant.driver.stop()

    thread = threading.Thread(target=serve_in_thread, name="mimika-serve", daemon=True)
    thread.start()
    bound.wait()
    previous = signal.signal(signal.SIGTERM, lambda *_: assistant.driver.stop())
    try:
        if not failure:
            assistant.run()
    finally:
        assistant.close()
        server.stop()
        thread.join(timeout=5.0)
        signal.signal(signal.SIGTERM, previous)
    if failure:
        raise failure[0]
    click.echo("mimika serve: stopped", err=True)
    sys.stderr.flush()
