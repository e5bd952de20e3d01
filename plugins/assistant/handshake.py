"""Who may talk to `mimika serve`: its binding and token, and each WebSocket handshake
(a web page's Origin must be allowed, then the token must match; with --web a plain HTTP
request is a page request, under the same token rule)."""

from __future__ import annotations

import hmac
import ipaddress
import logging
from collections.abc import Iterable
from http import HTTPStatus
from typing import Any
from urllib.parse import parse_qs, urlsplit

from websockets.asyncio.server import ServerConnection
from websockets.datastructures import MultipleValuesError
from websockets.http11 import Request, Response

from mimika.pipeline.api import ConfigError

log = logging.getLogger(__name__)


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


DEFAULT_PORTS = {"http": 80, "https": 443, "ws": 80, "wss": 443}
MAX_LOGGED = 100
"""Distinct refused origins logged (once each); beyond this a flood logs nothing more."""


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


class Handshake:
    """The server's answer to each connection attempt before it becomes a client."""

    def __init__(self, origins: frozenset[str], token: str | None, web: Any) -> None:
        self.origins, self.token, self.web = origins, token, web
        self._refused: set[str] = set()
        """Origins refused so far: each is logged once, not on every reconnect."""

    async def check(self, connection: ServerConnection, request: Request) -> Response | None:
        """The handshake: a web page's Origin must be allowed, then the token must match.
        With --web, a plain HTTP request is a page request (the token rules apply too)."""
        web = self.web
        if web is not None and web.is_page_request(request):
            try:
                origin = normal_origin(request.headers.get("Origin") or "")
            except MultipleValuesError:
                origin = None
            allowed = origin if origin is not None and origin in self.origins else None
            return await web.http(request, self._authorize(connection, request), allowed)
        refused = self._check_origin(connection, request)
        return refused if refused is not None else self._authorize(connection, request)

    def _check_origin(self, connection: ServerConnection, request: Request) -> Response | None:
        try:
            origin = request.headers.get("Origin")
        except MultipleValuesError:
            return connection.respond(HTTPStatus.FORBIDDEN, "more than one Origin header\n")
        if origin is None or normal_origin(origin) in self.origins:
            return None
        if self.web is not None and self.web.page_origin(origin, request):
            return None
        shown = origin[:100]
        if shown not in self._refused and len(self._refused) < MAX_LOGGED:
            self._refused.add(shown)
            log.warning("refused a connection from origin %s (logged once)", shown)
        hint = f"start the server with --allow-origin {shown} to let its pages connect"
        return connection.respond(HTTPStatus.FORBIDDEN, f"origin {shown} is not allowed; {hint}\n")

    def _authorize(self, connection: ServerConnection, request: Request) -> Response | None:
        token = self.token
        if not token:
            return None
        query = parse_qs(urlsplit(request.path).query).get("token", [""])[0]
        header = request.headers.get("Authorization", "")
        given = header[7:] if header.startswith("Bearer ") else query
        if hmac.compare_digest(given.encode(), token.encode()):
            return None
        return connection.respond(HTTPStatus.UNAUTHORIZED, "a valid token is needed (?token=... or Bearer)\n")
