"""`mimika serve`: the assistant's face, driven over a WebSocket with JSON messages.

One face, many clients: every client may queue speech, and every client sees every
event (`started`, `word`, `emotion`, `finished`), so a caption display and a
chat client can share one face. Events come from the live driver's threads and
are handed to the asyncio loop; each carries `clock`, the sink's media time read
just before it is sent, so a client can tell how late it is (see docs/protocol.md).
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import ipaddress
import logging
import signal
import time
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from http import HTTPStatus
from typing import Any
from urllib.parse import parse_qs, urlsplit

import websockets
from websockets.asyncio.server import ServerConnection, serve
from websockets.datastructures import MultipleValuesError
from websockets.http11 import Request, Response

from mimika.pipeline.api import ConfigError, MimikaError

from .events import AssistantEvent, event_to_message
from .protocol import (
    PROTOCOL_VERSION,
    Cancel,
    Chat,
    Interrupt,
    Limits,
    Listen,
    Ping,
    ProtocolError,
    Say,
    SetEmotion,
    Watch,
    encode,
    error_event,
    parse_message,
)
from .responders import Responder, SentenceSplitter
from .voice_server import ServerVoice

log = logging.getLogger(__name__)

MAX_UNREAD = 4 * 1024 * 1024
"""Bytes of events waiting for one client before it is dropped as not reading."""


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


DEFAULT_PORTS = {"http": 80, "https": 443, "ws": 80, "wss": 443}


def normal_origin(value: str) -> str | None:
    """An Origin as the browser serializes it (scheme://host[:port], lower case, no default
    port), or None when `value` is not one."""
    try:
        parts = urlsplit(value.strip())
        port = parts.port
    except ValueError:
        return None
    scheme, host = parts.scheme.lower(), (parts.hostname or "").lower()
    if not scheme or not host or parts.path not in ("", "/") or parts.query or parts.fragment:
        return None
    if parts.username is not None or parts.password is not None:
        return None
    if ":" in host:
        host = f"[{host}]"
    return (
        f"{scheme}://{host}"
        if port is None or DEFAULT_PORTS.get(scheme) == port
        else f"{scheme}://{host}:{port}"
    )


def check_origins(origins: Iterable[str], where: str = "--allow-origin") -> tuple[str, ...]:
    """The allowed origins, normalized; a value that is not an origin is a one-line error."""
    checked = []
    for value in origins:
        origin = normal_origin(value) if isinstance(value, str) else None
        if origin is None:
            raise ConfigError(
                f"{where}: {value!r} is not an origin; write it as a browser sends it, "
                "scheme://host[:port], e.g. http://localhost:3000"
            )
        checked.append(origin)
    return tuple(dict.fromkeys(checked))


def check_binding(host: str, token: str | None) -> None:
    """Anything but loopback lets other machines drive the face: that needs a token."""
    token = token or None
    if token is not None and not token.strip():
        raise ConfigError("--token: is only whitespace; use at least 8 characters that are not")
    if token is not None and token != token.strip():
        raise ConfigError("--token: has whitespace at its start or end (a stray newline in MIMIKA_TOKEN?)")
    if token is not None and len(token) < 8:
        raise ConfigError("--token: use at least 8 characters")
    if not is_loopback(host) and not token:
        raise ConfigError(
            f"--host {host}: binding to a non-loopback address needs --token (or MIMIKA_TOKEN), "
            "so that only clients who know it can drive the face"
        )


@dataclass
class ServerOptions:
    host: str = "127.0.0.1"
    port: int = 8765
    token: str | None = None
    limits: Limits = field(default_factory=Limits)
    allow_origins: tuple[str, ...] = ()
    """Web pages (by Origin) that may connect; clients that send no Origin (not browsers)
    always may. Any page can open ws://127.0.0.1, so the rest are refused (403)."""
    web: Any = None
    """`serve --web`: plugins.web's WebSide, which answers plain HTTP requests (the page,
    the model), lets in the page's own origin, and sends `watch`ers frames and audio."""


class AssistantServer:
    """Serves one Assistant (the Python API) to any number of WebSocket clients."""

    def __init__(
        self,
        assistant: Any,
        options: ServerOptions,
        responder: Responder | None = None,
        listener: Callable[[], Any] | None = None,
    ) -> None:
        check_binding(options.host, options.token)
        self._origins = frozenset(check_origins(options.allow_origins))
        self.assistant = assistant
        self.options = options
        self.responder = responder
        """Answers `chat` messages; None: they get a `no_responder` error."""
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="mimika-responder")
        self._turn_lock: asyncio.Lock | None = None
        self._turn = 0
        """Bumped by interrupt: a chat turn still being answered stops queuing sentences."""
        self._tasks: set[asyncio.Future] = set()
        self.clients: set[ServerConnection] = set()
        self.loop: asyncio.AbstractEventLoop | None = None
        self.port: int | None = None
        self._stop: asyncio.Event | None = None
        self._unsubscribe: Callable[[], None] | None = None
        self.voice = ServerVoice(self, listener) if listener is not None else None
        """Answers `listen` messages (voice_server.py); None: they get a `no_listener` error."""

    # --- events from the driver's threads ------------------------------------------

    def _on_event(self, event: AssistantEvent) -> None:
        loop = self.loop
        if loop is not None and not loop.is_closed():
            with contextlib.suppress(RuntimeError):  # the loop is closing
                loop.call_soon_threadsafe(self._broadcast, event)

    def _broadcast(self, event: AssistantEvent) -> None:
        message = event_to_message(event)
        message["clock"] = self.assistant.now()
        message["mono"] = time.monotonic()
        websockets.broadcast(self._readers(), encode(message))

    def _readers(self) -> list[ServerConnection]:
        """Clients that keep up; one that lets MAX_UNREAD pile up is dropped, since a
        broadcast has no backpressure and would buffer for it without end."""
        readers = []
        for connection in list(self.clients):
            transport = getattr(connection, "transport", None)
            unread = transport.get_write_buffer_size() if transport is not None else 0
            if unread > MAX_UNREAD and transport is not None:
                self.clients.discard(connection)
                log.warning("dropped a client that stopped reading (%d bytes unread)", unread)
                transport.abort()  # a close frame would only queue behind the rest
            else:
                readers.append(connection)
        return readers

    # --- clients ---------------------------------------------------------------------

    def _check_request(self, connection: ServerConnection, request: Request) -> Response | None:
        """The handshake: a web page's Origin must be allowed, then the token must match.
        With --web, a plain HTTP request is a page request (the token rules apply too)."""
        web = self.options.web
        if web is not None and web.is_page_request(request):
            return web.http(request, self._authorize(connection, request))
        refused = self._check_origin(connection, request)
        return refused if refused is not None else self._authorize(connection, request)

    def _check_origin(self, connection: ServerConnection, request: Request) -> Response | None:
        try:
            origin = request.headers.get("Origin")
        except MultipleValuesError:
            return connection.respond(HTTPStatus.FORBIDDEN, "more than one Origin header\n")
        if origin is None or normal_origin(origin) in self._origins:
            return None
        if self.options.web is not None and self.options.web.page_origin(origin, request):
            return None
        shown = origin[:100]
        log.info("refused a connection from origin %s", shown)
        hint = f"start the server with --allow-origin {shown} to let its pages connect"
        return connection.respond(HTTPStatus.FORBIDDEN, f"origin {shown} is not allowed; {hint}\n")

    def _authorize(self, connection: ServerConnection, request: Request) -> Response | None:
        token = self.options.token
        if not token:
            return None
        query = parse_qs(urlsplit(request.path).query).get("token", [""])[0]
        header = request.headers.get("Authorization", "")
        given = header[7:] if header.startswith("Bearer ") else query
        if hmac.compare_digest(given.encode(), token.encode()):
            return None
        return connection.respond(HTTPStatus.UNAUTHORIZED, "a valid token is needed (?token=... or Bearer)\n")

    async def _handle(self, connection: ServerConnection) -> None:
        self.clients.add(connection)
        try:
            await connection.send(
                encode(
                    {
                        "type": "ready",
                        "protocol": PROTOCOL_VERSION,
                        "clock": self.assistant.now(),
                        "max_message_bytes": self.options.limits.max_message_bytes,
                        "max_queue": self.options.limits.max_queue,
                        "responder": self.responder is not None,
                        "web": self.options.web is not None,
                    }
                )
            )
            async for raw in connection:
                reply = self._answer(raw, connection)
                if reply is not None:
                    await connection.send(encode(reply))
        except websockets.ConnectionClosed:
            pass
        finally:
            self.clients.discard(connection)
            if self.options.web is not None:
                self.options.web.forget(connection)

    def _answer(self, raw: str | bytes, connection: ServerConnection) -> dict[str, Any] | None:
        """What to send back to the sender alone; never raises."""
        ref = None
        try:
            message = parse_message(raw, self.options.limits)
            ref = message.ref
            if isinstance(message, Chat):
                self._start_chat(connection, message)
                return None
            if isinstance(message, Listen):
                if self.voice is None:
                    hint = "start the server with --listen, or give its profile a listener: section"
                    raise ProtocolError("no_listener", f"listen: this server has no microphone; {hint}", ref)
                self.voice.listen(message.on, ref)
                return None
            if isinstance(message, Watch):
                if self.options.web is None:
                    raise ProtocolError("no_web", "watch: this server has no page (start it with --web)", ref)
                self.options.web.watch(connection)
                return None
            return self._dispatch(message)
        except ProtocolError as exc:
            return error_event(exc.code, exc.message, exc.ref)
        except MimikaError as exc:  # e.g. the synthesizer refused the text
            return error_event("failed", str(exc), ref)
        except Exception as exc:  # a bug must not stop the server: report it and go on
            log.exception("message handling failed")
            return error_event("internal", f"{type(exc).__name__}: {exc}")

    def _dispatch(self, message: Any) -> dict[str, Any] | None:
        assistant = self.assistant
        if isinstance(message, Say):
            if assistant.pending() >= self.options.limits.max_queue:
                raise ProtocolError(
                    "queue_full",
                    f"{self.options.limits.max_queue} utterances are already waiting; try again later",
                    message.ref,
                )
            handle = assistant.say(message.text)
            queued = {"type": "queued", "id": handle.id, "clock": assistant.now(), "mono": time.monotonic()}
            return _with_ref(queued, message.ref)
        if isinstance(message, Interrupt):
            self._turn += 1
            assistant.interrupt()
            return None
        if isinstance(message, Cancel):
            if not assistant.cancel(message.id):
                raise ProtocolError(
                    "unknown_id", f"cancel: no waiting or speaking utterance {message.id}", message.ref
                )
            return None
        if isinstance(message, SetEmotion):
            assistant.set_emotion(message.name, message.intensity)
            return None
        if isinstance(message, Ping):
            return _with_ref({"type": "pong", "clock": assistant.now(), "time": time.time()}, message.ref)
        raise ProtocolError("bad_type", f"unhandled message {type(message).__name__}")

    # --- running ----------------------------------------------------------------------

    async def run(self, ready: Callable[[str], None] | None = None) -> None:
        """Serve until stop() (or SIGINT/SIGTERM); `ready` gets the URL once bound."""
        self.loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        self._unsubscribe = self.assistant.add_listener(self._on_event)
        if self.options.web is not None:
            self.options.web.start(self.loop)
        for sig in (signal.SIGINT, signal.SIGTERM):
            with contextlib.suppress(NotImplementedError, RuntimeError, ValueError):
                self.loop.add_signal_handler(sig, self._stop.set)
        limits = self.options.limits
        try:
            async with serve(
                self._handle,
                self.options.host,
                self.options.port,
                process_request=self._check_request,
                max_size=limits.max_frame_bytes,
                max_queue=32,
                compression=None,
            ) as server:
                sockets = list(server.sockets)
                self.port = sockets[0].getsockname()[1] if sockets else self.options.port
                host = self.options.host
                shown = f"[{host}]" if ":" in host else host
                if ready is not None:
                    ready(f"ws://{shown}:{self.port}/")
                await self._stop.wait()
        except OSError as exc:
            where = f"--host {self.options.host} --port {self.options.port}"
            raise ConfigError(f"{where}: cannot listen ({exc.strerror or exc})") from None
        finally:
            if self._unsubscribe is not None:
                self._unsubscribe()
            if self.voice is not None:
                self.voice.close()
            for task in list(self._tasks):
                task.cancel()
            self._executor.shutdown(wait=False, cancel_futures=True)

    def stop(self) -> None:
        if self.loop is not None and self._stop is not None and not self.loop.is_closed():
            with contextlib.suppress(RuntimeError):  # closed meanwhile: it has stopped already
                self.loop.call_soon_threadsafe(self._stop.set)

    # --- chat turns: the responder answers, its sentences are spoken as they come --------

    def _start_chat(self, connection: ServerConnection, message: Chat) -> None:
        if self.responder is None:
            hint = "start the server with --responder (echo, rules, command ...)"
            raise ProtocolError("no_responder", f"chat: this server has no responder; {hint}", message.ref)
        task = asyncio.ensure_future(self._chat_turn(connection, message, self._turn))
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    async def _chat_turn(self, connection: ServerConnection, message: Chat, turn: int) -> None:
        """One turn at a time; each sentence is queued as soon as the responder completes it.
        `turn` is the interrupt count when the message came: a turn still waiting when an
        interrupt comes is dropped with the rest (answered `replied`, interrupted, no ids)."""
        if self._turn_lock is None:
            self._turn_lock = asyncio.Lock()
        async with self._turn_lock:
            loop = asyncio.get_running_loop()
            ids: list[int] = []
            ref = message.ref
            if self._turn != turn:
                await _send(connection, _with_ref({"type": "replied", "ids": ids, "interrupted": True}, ref))
                return
            assert self.responder is not None
            pieces = self.responder.respond(message.text)
            splitter = SentenceSplitter()
            try:
                piece: str | None = ""
                while piece is not None and self._turn == turn:
                    piece = await loop.run_in_executor(self._executor, next, pieces, None)
                    for sentence in splitter.flush() if piece is None else splitter.feed(piece):
                        if self._turn != turn:
                            break
                        await _send(connection, self._say_sentence(sentence, ref, ids))
                done = {"type": "replied", "ids": ids, "interrupted": self._turn != turn}
                await _send(connection, _with_ref(done, ref))
            except ProtocolError as exc:
                await _send(connection, error_event(exc.code, exc.message, ref))
            except MimikaError as exc:
                await _send(connection, error_event("responder_failed", str(exc), ref))
            except Exception as exc:  # a responder's bug ends its turn, not the server
                log.exception("responder failed")
                await _send(connection, error_event("responder_failed", f"{type(exc).__name__}: {exc}", ref))
            finally:
                with contextlib.suppress(Exception):
                    await loop.run_in_executor(self._executor, _close, pieces)

    def _say_sentence(self, sentence: str, ref: Any, ids: list[int]) -> dict[str, Any]:
        if self.assistant.pending() >= self.options.limits.max_queue:
            raise ProtocolError(
                "queue_full", "chat: the queue is full; the rest of the reply is dropped", ref
            )
        handle = self.assistant.say(sentence)
        ids.append(handle.id)
        now = self.assistant.now()
        return _with_ref(
            {"type": "queued", "id": handle.id, "text": sentence, "clock": now, "mono": time.monotonic()}, ref
        )


async def _send(connection: ServerConnection, event: dict[str, Any]) -> None:
    with contextlib.suppress(websockets.ConnectionClosed):
        await connection.send(encode(event))


def _close(pieces: Any) -> None:
    close = getattr(pieces, "close", None)
    if close is not None:
        close()


def _with_ref(event: dict[str, Any], ref: Any) -> dict[str, Any]:
    if ref is not None:
        event["ref"] = ref
    return event
