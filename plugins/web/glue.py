"""What `mimika serve --web` adds to the server: the page, its origin, and the viewers.

The server (plugins/assistant/server.py) asks this for three things: an answer to plain
HTTP requests (the page, the model: site.py), whether a WebSocket's Origin is the page's
own, and to add a connection that sent `watch` to the viewers. Viewers get every face
frame (renderer.py) and audio chunk (sink.py) as binary WebSocket frames, the same bytes
for all, encoded once; one that lets MAX_VIEWER_UNREAD pile up unsent is dropped, so a
slow viewer never makes the server buffer without bound.
"""

from __future__ import annotations

import asyncio
import contextlib
import ipaddress
import json
import logging
import os
import struct
import time
from http import HTTPStatus
from typing import Any

import websockets
from websockets.datastructures import Headers, MultipleValuesError
from websockets.http11 import Request, Response

from mimika.pipeline.api import ConfigError, LookChoice

from .export import export_model
from .looks import LookBusy, LookModels
from .renderer import WebRenderer
from .shaders import page_shaders
from .sink import WebSink
from .site import METHODS, SECURITY_HEADERS, PageFile, Site, content_security_policy

try:  # the kernel's send queue is read where the platform can tell it (Linux, not Windows)
    import fcntl
    import termios
except ImportError:  # pragma: no cover
    fcntl = termios = None  # type: ignore[assignment]

log = logging.getLogger(__name__)

MAX_LOGGED = 100
"""Distinct refused hosts logged (once each); beyond this a flood logs nothing more."""
MAX_VIEWER_UNREAD = 1024 * 1024
"""Bytes waiting to go to one viewer before it is dropped (about 20 s of frames and audio);
the MIMIKA_MAX_VIEWER_UNREAD environment variable sets another."""


def max_viewer_unread() -> int:
    value = os.environ.get("MIMIKA_MAX_VIEWER_UNREAD", "")
    try:
        return max(4096, int(value)) if value else MAX_VIEWER_UNREAD
    except ValueError:
        raise ConfigError(f"MIMIKA_MAX_VIEWER_UNREAD: {value[:40]!r} is not a number of bytes") from None


def _loopback_host(host: str) -> bool:
    name = host.rsplit(":", 1)[0] if not host.startswith("[") else host[1:].split("]", 1)[0]
    if name.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(name).is_loopback
    except ValueError:
        return False


class WebSide:
    """The page and its viewers for one AssistantServer."""

    def __init__(self, assistant: Any, loopback_only: bool) -> None:
        pipeline = assistant.pipeline
        renderer = pipeline.renderer if pipeline is not None else None
        if not isinstance(renderer, WebRenderer):
            raise ConfigError("serve --web: the profile's renderer must be `web` (--set renderer.use=web)")
        self.assistant = assistant
        self.renderer = renderer
        self.loopback_only = loopback_only
        """Bound to loopback (no token needed): only a loopback Host header is the page's own,
        so a DNS-rebound name cannot pass for it."""
        animator = assistant.driver.animator
        shading = renderer.shading
        self.site = Site(
            export_model(animator, renderer.config, shading), page_shaders(shading), renderer.config.title
        )
        self.looks = (
            LookModels(animator, lambda other: export_model(other, renderer.config, shading))
            if isinstance(animator, LookChoice) and animator.look_options()
            else None
        )
        """Where the page may ask for the face in another look (its Face and Hair pickers)."""
        self._refused_hosts: set[str] = set()
        self.viewers: set[Any] = set()
        self.loop: asyncio.AbstractEventLoop | None = None
        self.dropped = 0
        self.max_unread = max_viewer_unread()
        self.bytes_out = 0
        renderer.attach(animator, self.publish, assistant.now)
        sink = assistant.driver.sink
        self.sink = sink if isinstance(sink, WebSink) else None
        if self.sink is not None:
            self.sink.attach(self.publish, self.fade)

    # --- the server's questions ------------------------------------------------------

    def start(self, loop: asyncio.AbstractEventLoop) -> None:
        self.loop = loop

    def is_page_request(self, request: Request) -> bool:
        """A plain HTTP GET, not a WebSocket upgrade."""
        return "websocket" not in (_header(request, "Upgrade") or "").lower()

    def page_origin(self, origin: str | None, request: Request) -> bool:
        """The Origin is the page's own: the scheme and the Host this request was sent to."""
        host = _header(request, "Host") or ""
        if not origin or not host or (self.loopback_only and not _loopback_host(host)):
            return False
        return origin.lower() in (f"http://{host}".lower(), f"https://{host}".lower())

    def look_offer(self) -> dict[str, Any]:
        """For `ready`: the looks the page may ask the model in, and the one it is in now."""
        return {} if self.looks is None else self.looks.offer()

    async def http(
        self, request: Request, refused: Response | None, allowed_origin: str | None = None
    ) -> Response:
        """The answer to a page request; `refused` is the token check's refusal, if any (the
        page's code is public: it loads, then asks for the token). `allowed_origin`: the
        request's Origin where --allow-origin names it, whose page may fetch the files too
        (the module that embeds the face)."""
        if refused is not None and not self.site.is_public(request.path):
            return refused
        host = _header(request, "Host")
        if host is None or (self.loopback_only and not _loopback_host(host)):
            shown = (host or "(none)")[:100]
            if shown not in self._refused_hosts and len(self._refused_hosts) < MAX_LOGGED:
                self._refused_hosts.add(shown)
                log.warning("refused a page request for host %s (bound to loopback; logged once)", shown)
            return _response(HTTPStatus.FORBIDDEN, b"this server answers only to a loopback host name\n")
        model = None
        if self.looks is not None and request.method in METHODS:
            try:
                look = self.looks.asked(request.path)
            except ConfigError as error:
                return _response(HTTPStatus.BAD_REQUEST, f"{error}\n".encode())
            if look is not None:
                answered = await self._look_model(request, look, allowed_origin)
                if isinstance(answered, Response):
                    return answered
                model = answered
        answer = self.site.answer(
            request.method,
            request.path,
            _header(request, "Accept-Encoding") or "",
            _header(request, "If-None-Match") or "",
            model,
        )
        headers = dict(answer.headers)
        if answer.status in (HTTPStatus.OK, HTTPStatus.NOT_MODIFIED):  # a page file: its own server only
            headers["Content-Security-Policy"] = content_security_policy(host)
            if allowed_origin is not None:  # CORS for that page alone
                headers["Access-Control-Allow-Origin"] = allowed_origin
            headers["Vary"] = "Accept-Encoding, Origin"
        body = b"" if request.method == "HEAD" else answer.body
        return _response(answer.status, body, headers, length=len(answer.body))

    async def _look_model(
        self, request: Request, look: dict[str, str], allowed_origin: str | None
    ) -> PageFile | Response:
        """The model in another look, or why not: another site's page may not set a build
        going (an <img> on any site reaches a loopback server), one still building is a 503
        to retry, a build that failed a 500 (its error is logged)."""
        assert self.looks is not None
        if _header(request, "Sec-Fetch-Site") == "cross-site" and allowed_origin is None:
            return _response(
                HTTPStatus.FORBIDDEN, b"look: only this server's pages (and --allow-origin's) ask for one\n"
            )
        try:
            return await self.looks.model(look)
        except LookBusy:
            busy = b"look: still being built, ask again in a moment\n"
            return _response(HTTPStatus.SERVICE_UNAVAILABLE, busy, {"Retry-After": "2"})
        except Exception as error:
            return _response(
                HTTPStatus.INTERNAL_SERVER_ERROR,
                f"look: could not build it ({type(error).__name__})\n".encode(),
            )

    def close(self) -> None:
        """The server stops: no look is built any more."""
        if self.looks is not None:
            self.looks.close()

    def watch(self, connection: Any) -> None:
        self.viewers.add(connection)

    def forget(self, connection: Any) -> None:
        self.viewers.discard(connection)

    # --- from the renderer's and the sink's threads --------------------------------------

    def publish(self, data: bytes) -> None:
        loop = self.loop
        if loop is not None and not loop.is_closed() and self.viewers:
            with contextlib.suppress(RuntimeError):  # the loop is closing
                loop.call_soon_threadsafe(self._send, data)

    def fade(self, start: float, end: float) -> None:
        """An interrupt: every viewer fades what it plays now (JSON, in order with the audio)."""
        loop = self.loop
        if loop is not None and not loop.is_closed():
            message = {"type": "fade", "time": start, "end": end}
            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(self._send_fade, message)

    def _send_fade(self, message: dict[str, Any]) -> None:
        message.update(clock=self.assistant.now(), mono=time.monotonic())
        websockets.broadcast(self._keeping_up(), json.dumps(message))

    def _send(self, data: bytes) -> None:
        viewers = self._keeping_up()
        self.bytes_out += len(data) * len(viewers)
        websockets.broadcast(viewers, data)

    def _keeping_up(self) -> list[Any]:
        kept = []
        for connection in list(self.viewers):
            transport = getattr(connection, "transport", None)
            unread = _unsent(transport) if transport is not None else 0
            if transport is not None and unread > self.max_unread:
                self.viewers.discard(connection)
                self.dropped += 1
                log.warning("dropped a viewer that stopped reading (%d bytes unsent)", unread)
                transport.abort()
            else:
                kept.append(connection)
        return kept


def _unsent(transport: Any) -> int:
    """Bytes written to a viewer and not yet taken by it: asyncio's buffer plus the kernel's
    send queue (Linux: TIOCOUTQ), which on loopback can hold megabytes on its own."""
    unsent = int(transport.get_write_buffer_size())
    sock = transport.get_extra_info("socket")
    if sock is not None and fcntl is not None and hasattr(termios, "TIOCOUTQ"):
        with contextlib.suppress(OSError, ValueError):
            unsent += struct.unpack("i", fcntl.ioctl(sock.fileno(), termios.TIOCOUTQ, b"\0\0\0\0"))[0]
    return unsent


def _header(request: Request, name: str) -> str | None:
    """One header's value; None when absent or sent more than once (ambiguous: refused)."""
    try:
        return request.headers.get(name)
    except MultipleValuesError:
        return None


def _response(
    status: HTTPStatus, body: bytes, headers: dict[str, str] | None = None, length: int | None = None
) -> Response:
    """`length`: the Content-Length (a HEAD answer's is its GET's, with no body)."""
    fields = {"Content-Type": "text/plain; charset=utf-8", **SECURITY_HEADERS, **(headers or {})}
    if status != HTTPStatus.NOT_MODIFIED:
        fields["Content-Length"] = str(len(body) if length is None else length)
    return Response(status.value, status.phrase, Headers(fields), body)
