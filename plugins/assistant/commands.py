"""The `chat` and `serve` commands, added to `mimika` through the mimika_commands hook."""

from __future__ import annotations

import asyncio
import signal
import sys
import threading
from pathlib import Path
from typing import Any

import click
from pydantic import BaseModel, ConfigDict, Field

from mimika.pipeline.api import (
    BuildContext,
    ConfigError,
    StageError,
    command_registry,
    limit,
    load_profile,
    validate_section,
)

from .protocol import Limits
from .responders import Responder, build_responder, parse_options


def _assistant(profile: str, overrides: tuple[str, ...], registry: Any) -> Any:
    from .assistant import Assistant

    return Assistant.from_profile(profile, overrides, registry)


def responder_options(fallback: str | None):
    """The options that choose and set up a responder, shared by chat and serve; without
    them the profile's `responder:` section chooses, else `fallback` (None: no responder)."""
    otherwise = f", else {fallback}" if fallback else ", else none (with --web: rules)"

    def decorate(function):
        for option in reversed(
            [
                click.option(
                    "--responder",
                    "-r",
                    help=f"Who answers: echo, rules, command ... [default: the profile's responder:{otherwise}]",
                ),
                click.option(
                    "--rules", "rules_path", type=click.Path(path_type=Path), help="Rules file (-r rules)."
                ),
                click.option("--command", metavar="'PROGRAM ARGS'", help="Program per turn (-r command)."),
                click.option("--timeout", type=float, help="Seconds a command turn may take (default 30)."),
                click.option(
                    "--responder-set",
                    "responder_settings",
                    multiple=True,
                    metavar="KEY=VALUE",
                    help="Responder option.",
                ),
            ]
        ):
            function = option(function)
        return function

    return decorate


def make_responder(
    registry: Any, name: str | None, rules_path, command, timeout, settings, profile: Any = None
) -> Responder | None:
    """The chosen responder, its options checked; None when none is chosen. The command line
    wins; without --responder (or --rules, --command) the profile's `responder:` section
    chooses, and --responder-set adds to its options."""
    options = parse_options(settings)
    where = None
    chosen = dict(profile.section("responder")) if profile is not None else {}
    if name is None and rules_path is None and command is None and chosen:
        where = f"{profile.origin('responder')}: responder"
        name = chosen.pop("use", None)
        if not isinstance(name, str):
            raise ConfigError(f"{where}.use: must be a responder name (echo, rules, command ...)")
        options = {**chosen, **options}
    if rules_path is not None:
        name, options["path"] = _implied(name, "rules", "--rules"), str(rules_path)
    if command is not None:
        name, options["command"] = _implied(name, "command", "--command"), command
    if timeout is not None:
        if name != "command":
            raise ConfigError("--timeout goes with the command responder (--command)")
        options["timeout"] = timeout
    if name is None:
        if options:
            raise ConfigError("--responder-set needs --responder")
        return None
    return build_responder(registry, name, options, BuildContext(registry=registry), where)


def check_responder_section(profile: Any, registry: Any) -> None:
    """`mimika check`: build the profile's responder as serve and chat would, then close it."""
    responder = make_responder(registry, None, None, None, None, (), profile)
    if responder is not None:
        responder.close()


def check_serve_section(profile: Any, registry: Any) -> None:
    """`mimika check`: the `serve:` section, validated as serve validates it."""
    validate_section(ServeConfig, profile.section("serve"), f"{profile.origin('serve')}: serve")


def _implied(current: str | None, wanted: str, option: str) -> str:
    if current not in (None, "echo", wanted):
        raise ConfigError(f"{option} goes with --responder {wanted}, not --responder {current}")
    return wanted


@click.command()
@click.option("--profile", "-p", default="assistant", show_default=True, help="Profile name or path.")
@click.option(
    "--set", "overrides", multiple=True, metavar="SECTION.KEY=VALUE", help="Override a profile key."
)
@responder_options(fallback="echo")
@click.option(
    "--queue/--barge-in", "queue_lines", default=False, help="At a terminal: queue new lines, or interrupt."
)
@click.option(
    "--listen", is_flag=True, help="Voice in: the microphone (the profile's listener:) is heard as turns."
)
@click.option(
    "--listen-set",
    "listen_settings",
    multiple=True,
    metavar="KEY=VALUE",
    help="Listener option, e.g. source=wav, path=question.wav (docs/listening.md).",
)
def chat(
    profile, overrides, responder, rules_path, command, timeout, responder_settings, queue_lines,
    listen, listen_settings,
):  # fmt: skip
    """Type a line; the face speaks the reply, sentence by sentence.

    Piped input (`program | mimika chat`) is spoken line by line as it arrives,
    and the command ends when the last line has been heard. With --listen, what the
    microphone hears is answered too, and speaking over the reply interrupts it.
    """
    from .chat import Chat
    from .listening import build_listener

    registry = command_registry()
    chosen = load_profile(profile, registry, overrides, sections=())
    if listen_settings and not listen:
        raise ConfigError("--listen-set needs --listen")
    answerer = make_responder(registry, responder, rules_path, command, timeout, responder_settings, chosen)
    if answerer is None:
        answerer = build_responder(registry, "echo")
    try:
        ear = build_listener(registry, chosen, parse_options(listen_settings)) if listen else None
        assistant = _assistant(profile, overrides, registry)
    except BaseException:
        answerer.close()
        raise
    session = Chat(assistant, answerer, barge_in=not queue_lines, listener=ear)
    session.run()
    if session.failed:  # the driver stopped (run() normally raises it already)
        raise StageError(session.failed)


class ServeConfig(BaseModel):
    """A profile's `serve:` section (the command line adds to it)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    allow_origin: list[str] = Field(default_factory=list)
    """Web pages (their Origin, scheme://host[:port]) that may connect, as --allow-origin."""


def serve_origins(profile: Any, given: tuple[str, ...]) -> tuple[str, ...]:
    """The allowed origins of the profile's `serve:` section and of --allow-origin, checked."""
    from .handshake import check_origins

    where = f"{profile.origin('serve')}: serve"
    config = validate_section(ServeConfig, profile.section("serve"), where)
    return check_origins(config.allow_origin, f"{where}.allow_origin") + check_origins(given)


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
    "--allow-origin",
    "allow_origins",
    multiple=True,
    metavar="ORIGIN",
    help="A web page's origin (http://host:port) that may connect; repeatable [profile: serve.allow_origin].",
)
@click.option(
    "--max-message-bytes",
    default=lambda: int(limit("max_message_bytes")),
    show_default="16384, or MIMIKA_MAX_MESSAGE_BYTES",
    type=click.IntRange(64),
    help="Larger messages get an error back.",
)
@click.option(
    "--max-queue",
    default=lambda: int(limit("max_queue_depth")),
    show_default="16, or MIMIKA_MAX_QUEUE_DEPTH",
    type=click.IntRange(1),
    help="Utterances waiting at once, all clients together.",
)
@click.option(
    "--web", is_flag=True, help="Also serve a page with the face at http://HOST:PORT/ (docs/web.md)."
)
@click.option(
    "--listen", is_flag=True, help="Listen from the start (clients turn it on and off with `listen`)."
)
@click.option("--listen-set", "listen_settings", multiple=True, metavar="KEY=VALUE", help="Listener option.")
@responder_options(fallback=None)
def serve(
    profile, overrides, host, port, token, allow_origins, max_message_bytes, max_queue, web, listen,
    listen_settings, **responder_choice
):  # fmt: skip
    """Drive the face over a WebSocket: JSON messages say, interrupt, emotion, and with a
    --responder also chat (docs/protocol.md).

    With --web the same port also serves a page that draws the face (docs/web.md).
    """
    from .handshake import check_binding
    from .server import AssistantServer, ServerOptions

    check_binding(host, token)  # before building anything: a refused binding costs nothing
    limits = Limits(max_message_bytes=max_message_bytes, max_queue=max_queue)
    registry = command_registry()
    choice = responder_choice
    if web:  # the page draws and plays: frames and audio go to it, paced by the wall clock
        overrides = ("renderer.use=web", "audio.use=web", "live.fps=60", *overrides)
    chosen = load_profile(profile, registry, overrides, sections=())
    web = web or chosen.section("renderer").get("use") == "web"
    origins = serve_origins(chosen, allow_origins)
    ears = _listener_factory(registry, chosen, listen or bool(listen_settings), listen_settings)
    answerer = make_responder(
        registry, choice["responder"], choice["rules_path"], choice["command"], choice["timeout"],
        choice["responder_settings"], chosen,
    )  # fmt: skip
    if web and answerer is None:  # the page's chat box answers: the demo rules, unless chosen
        answerer = build_responder(registry, "rules")
        click.echo(
            "mimika serve: the page's chat is answered by the demo rules (--responder to choose)", err=True
        )
    try:
        assistant = _assistant(profile, overrides, registry)
        try:
            assistant.open()  # the sink is ready before the first client can connect
        except BaseException:
            assistant.close()
            raise
    except BaseException:
        if answerer is not None:
            answerer.close()
        raise
    try:
        page = _web_side(assistant, host) if web else None
    except BaseException:
        assistant.close()
        if answerer is not None:
            answerer.close()
        raise
    options = ServerOptions(host, port, token, limits, origins, page)
    server = AssistantServer(assistant, options, answerer, ears)
    bound = threading.Event()
    failure: list[BaseException] = []

    def announce(url: str) -> None:
        click.echo(f"mimika serve: listening on {url} (profile {profile})", err=True)
        if page is not None:
            click.echo(f"mimika serve: the page is at http{url[2:]}", err=True)
        if listen and server.voice is not None:
            server.voice.listen(True)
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
        if answerer is not None:
            answerer.close()
    if failure:
        raise failure[0]
    click.echo("mimika serve: stopped", err=True)
    sys.stderr.flush()


def _web_side(assistant: Any, host: str) -> Any:
    """The page and its viewers (the registry's "page" named "web": plugins/web), for `--web`
    or a profile's `renderer: {use: web}`."""
    from .handshake import is_loopback

    registry = assistant.pipeline.registry if assistant.pipeline is not None else None
    page = BuildContext(registry=registry).capability("page", "web")
    return page(assistant, loopback_only=is_loopback(host))


def _listener_factory(registry: Any, profile: Any, wanted: bool, settings: tuple[str, ...]) -> Any:
    """Builds serve's listener for each `listen` on, when --listen or the profile's `listener:`
    asks for one; its options are checked now (the first one built is kept for the first use)."""
    from .listening import build_listener

    if not wanted and not profile.section("listener"):
        return None
    options = parse_options(settings)
    first = [build_listener(registry, profile, options)]
    return lambda: first.pop() if first else build_listener(registry, profile, options)
