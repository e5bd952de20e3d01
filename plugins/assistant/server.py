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
import logging
import signal
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import websockets
from websockets.asyncio.server import ServerConnection, serve

from mimika.pipeline.api import ConfigError, MimikaError, VoiceChoice

from .chat_turns import ChatTurns
from .events import AssistantEvent, event_to_message
from .handshake import Handshake, check_binding, check_origins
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
    Voice,
    Watch,
    encode,
    error_event,
    parse_message,
    with_ref,
)
from .responders import Responder
from .voice_server import ServerVoice

log = logging.getLogger(__name__)

MAX_UNREAD = 4 * 1024 * 1024
"""Bytes of events waiting for one client before it is dropped as not reading."""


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
        self.handshake = Handshake(
            frozenset(check_origins(options.allow_origins)), options.token, options.web
        )
        self.assistant = assistant
        self.options = options
        self.responder = responder
        """Answers `chat` messages; None: they get a `no_responder` error."""
        self.turns = ChatTurns(assistant, responder, options.limits.max_queue)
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
                        "listener": self.voice is not None,
                        **self._voice_offer(),
                        "web": self.options.web is not None,
                        **(self.options.web.look_offer() if self.options.web is not None else {}),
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
            if self.voice is not None and self.voice.hears(connection):  # its microphone went with it
                self.voice.listen(False)

    def _answer(self, raw: str | bytes, connection: ServerConnection) -> dict[str, Any] | None:
        """What to send back to the sender alone; never raises."""
        ref = None
        try:
            if isinstance(raw, bytes) and self.voice is not None and self.voice.hears(connection):
                refused = self.voice.page_audio(raw)  # the page's microphone (page_mic.py)
                return None if refused is None else error_event("binary", refused)
            message = parse_message(raw, self.options.limits)
            ref = message.ref
            if isinstance(message, Chat):
                self.turns.start(connection, message)
                return None
            if isinstance(message, Listen):
                if self.voice is None:
                    hint = "start the server with --listen, or give its profile a listener: section"
                    raise ProtocolError("no_listener", f"listen: this server has no microphone; {hint}", ref)
                self.voice.listen(message.on, ref, connection if message.source == "page" else None)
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
            return with_ref(queued, message.ref)
        if isinstance(message, Interrupt):
            self.turns.interrupt()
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
        if isinstance(message, Voice):
            synthesizer = self._voices()
            if synthesizer is None:
                raise ProtocolError(
                    "no_voices", "voice: this server's synthesizer has one voice", message.ref
                )
            synthesizer.use_voice(message.name)  # a ConfigError for an unknown one: `failed`
            return with_ref({"type": "voice", "name": synthesizer.current_voice()}, message.ref)
        if isinstance(message, Ping):
            return with_ref({"type": "pong", "clock": assistant.now(), "time": time.time()}, message.ref)
        raise ProtocolError("bad_type", f"unhandled message {type(message).__name__}")

    def _voice_offer(self) -> dict[str, Any]:
        synthesizer = self._voices()
        if synthesizer is None:
            return {}
        return {"voices": synthesizer.voice_names(), "voice": synthesizer.current_voice()}

    def _voices(self) -> VoiceChoice | None:
        """The synthesizer, where its voice can be chosen (the page's voice picker)."""
        pipeline = getattr(self.assistant, "pipeline", None)
        synthesizer = getattr(pipeline, "synthesizer", None)
        return synthesizer if isinstance(synthesizer, VoiceChoice) else None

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
                process_request=self.handshake.check,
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
            if self.options.web is not None:
                self.options.web.close()
            self.turns.close()

    def stop(self) -> None:
        if self.loop is not None and self._stop is not None and not self.loop.is_closed():
            with contextlib.suppress(RuntimeError):  # closed meanwhile: it has stopped already
                self.loop.call_soon_threadsafe(self._stop.set)
