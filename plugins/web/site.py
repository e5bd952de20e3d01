"""The HTTP side of `serve --web`: the page's own files, from a fixed table, and nothing else.

No part of a URL reaches the file system: the files are read from the package when the
server starts and looked up by exact name, so `/../x`, `/%2e%2e/x` or `/static/x` are
simply not in the table (404). The model and the shaders are made once per server, and
each file's ETag and gzip body once with them: a second visit revalidates (304, no body)
instead of downloading the model again.
"""

from __future__ import annotations

import gzip
import hashlib
import json
import re
from dataclasses import dataclass
from http import HTTPStatus
from importlib import resources
from urllib.parse import urlsplit

PAGE_FILES = {
    "index.html": "text/html; charset=utf-8",
    "app.js": "text/javascript; charset=utf-8",
    "mimika-face.js": "text/javascript; charset=utf-8",
    "face.js": "text/javascript; charset=utf-8",
    "worklet.js": "text/javascript; charset=utf-8",
    "decoder.js": "text/javascript; charset=utf-8",
    "page.css": "text/css; charset=utf-8",
    "favicon.svg": "image/svg+xml",
}
"""The shipped page: plain WebGL2 JavaScript and an AudioWorklet, no build step. These are
the package's own code, public: the token guards the model, the shaders and the socket
(what shows or drives this server's face), so a page loads and then asks for it."""

ALIASES = {"": "index.html", "favicon.ico": "favicon.svg"}
"""Names browsers ask for on their own."""

METHODS = ("GET", "HEAD")
GZIP_LEVEL = 9

SECURITY_HEADERS = {
    "X-Content-Type-Options": "nosniff",
    "Content-Security-Policy": "default-src 'none'; frame-ancestors 'none'",
    "Cache-Control": "no-store",
    "Referrer-Policy": "no-referrer",
}
"""Every answer's headers; a page file's own replace the policy (CSP below, for its Host)
and the cache's (`no-cache`: kept, and revalidated by its ETag)."""

CSP = (
    "default-src 'self'; connect-src 'self' {sockets}; img-src 'self' blob: data:; "
    "style-src 'self'; script-src 'self'; frame-ancestors 'none'"
)
HOST_NAME = re.compile(r"^(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9.-]+)(:\d{1,5})?$")
"""A Host header that may go into the CSP as the page's own WebSocket server."""


def content_security_policy(host: str) -> str:
    """The page may connect to its own server only: ws:// and wss:// of the Host it was
    loaded from ('self' alone does not cover WebSockets in every browser)."""
    sockets = f"ws://{host} wss://{host}" if HOST_NAME.match(host) else ""
    return CSP.format(sockets=sockets).replace("'self' ;", "'self';")


@dataclass(frozen=True)
class PageFile:
    body: bytes
    kind: str
    etag: str
    gzipped: bytes | None
    """The body gzipped, where that is smaller (the model: its arrays compress)."""


@dataclass(frozen=True)
class Answer:
    status: HTTPStatus
    body: bytes
    headers: dict[str, str]


def page_file(body: bytes, kind: str) -> PageFile:
    packed = gzip.compress(body, GZIP_LEVEL, mtime=0)
    etag = '"' + hashlib.sha256(body).hexdigest()[:20] + '"'
    return PageFile(body, kind, etag, packed if len(packed) < 0.9 * len(body) else None)


def read_page_files(title: str = "Mimika") -> dict[str, tuple[bytes, str]]:
    """Path (as requested, without the leading slash) -> (body, content type)."""
    static = resources.files("mimika.plugins.web") / "static"
    files = {name: (static.joinpath(name).read_bytes(), kind) for name, kind in PAGE_FILES.items()}
    page, kind = files["index.html"]
    escaped = title.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    files["index.html"] = (page.replace(b"<title>Mimika</title>", f"<title>{escaped}</title>".encode()), kind)
    return files


def _plain(status: HTTPStatus, text: str, **headers: str) -> Answer:
    return Answer(status, text.encode(), {"Content-Type": "text/plain; charset=utf-8", **headers})


class Site:
    """The table of what the page may fetch: files, the model binary, the shaders as JSON."""

    def __init__(self, model: bytes, shaders: dict[str, str], title: str = "Mimika") -> None:
        files = read_page_files(title)
        files["model.bin"] = (model, "application/octet-stream")
        files["shaders.json"] = (json.dumps(shaders).encode(), "application/json")
        self.files = {name: page_file(body, kind) for name, (body, kind) in files.items()}

    def is_public(self, target: str) -> bool:
        """A file of the page's code (no token needed), not the server's model or shaders."""
        name = urlsplit(target).path[1:]
        return ALIASES.get(name, name) in PAGE_FILES

    def answer(
        self,
        method: str,
        target: str,
        accept_encoding: str = "",
        if_none_match: str = "",
        model: PageFile | None = None,
    ) -> Answer:
        """The answer to `method target` (such as `GET /face.js?token=...`): GET and HEAD
        only, a 304 where the browser holds this version, gzip where the browser takes it.
        `model`: the model binary of another look (the page's pickers), for this request's."""
        if method not in METHODS:
            return _plain(
                HTTPStatus.METHOD_NOT_ALLOWED,
                f"{method[:20]} is not answered here\n",
                Allow=", ".join(METHODS),
            )
        path = urlsplit(target).path
        name = path[1:] if path.startswith("/") else None
        found = self.files.get(ALIASES.get(name, name)) if name is not None else None
        if model is not None and name == "model.bin":
            found = model
        if found is None:
            return _plain(HTTPStatus.NOT_FOUND, "not found\n")
        headers = {"Content-Type": found.kind, "Cache-Control": "no-cache", "Vary": "Accept-Encoding"}
        body, etag = found.body, found.etag
        if found.gzipped is not None and _takes_gzip(accept_encoding):  # its own tag: another body
            body, etag = found.gzipped, etag[:-1] + '-gz"'
            headers["Content-Encoding"] = "gzip"
        headers["ETag"] = etag
        if etag in (tag.strip().removeprefix("W/") for tag in if_none_match.split(",")):
            return Answer(HTTPStatus.NOT_MODIFIED, b"", headers)
        return Answer(HTTPStatus.OK, body, headers)


def _takes_gzip(accept_encoding: str) -> bool:
    for item in accept_encoding.lower().split(","):
        name, _, params = item.strip().partition(";")
        if name.strip() in ("gzip", "*"):
            return params.replace(" ", "") not in ("q=0", "q=0.0", "q=0.00", "q=0.000")
    return False
