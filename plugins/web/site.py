"""The HTTP side of `serve --web`: the page's own files, from a fixed table, and nothing else.

No part of a URL reaches the file system: the files are read from the package when the
server starts and looked up by exact name, so `/../x`, `/%2e%2e/x` or `/static/x` are
simply not in the table (404). The model and the shaders are made once per server.
"""

from __future__ import annotations

import json
from http import HTTPStatus
from importlib import resources
from urllib.parse import urlsplit

PAGE_FILES = {
    "index.html": "text/html; charset=utf-8",
    "app.js": "text/javascript; charset=utf-8",
    "face.js": "text/javascript; charset=utf-8",
    "worklet.js": "text/javascript; charset=utf-8",
    "decoder.js": "text/javascript; charset=utf-8",
    "page.css": "text/css; charset=utf-8",
}
"""The shipped page: plain WebGL2 JavaScript and an AudioWorklet, no build step."""

SECURITY_HEADERS = {
    "X-Content-Type-Options": "nosniff",
    "Content-Security-Policy": (
        "default-src 'self'; connect-src 'self' ws: wss:; img-src 'self' blob: data:; "
        "style-src 'self'; script-src 'self'; frame-ancestors 'none'"
    ),
    "Cache-Control": "no-store",
    "Referrer-Policy": "no-referrer",
}


def read_page_files(title: str = "Mimika") -> dict[str, tuple[bytes, str]]:
    """Path (as requested, without the leading slash) -> (body, content type)."""
    static = resources.files("mimika.plugins.web") / "static"
    files = {name: (static.joinpath(name).read_bytes(), kind) for name, kind in PAGE_FILES.items()}
    page, kind = files["index.html"]
    escaped = title.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    files["index.html"] = (page.replace(b"<title>Mimika</title>", f"<title>{escaped}</title>".encode()), kind)
    files[""] = files["index.html"]
    return files


class Site:
    """The table of what the page may fetch: files, the model binary, the shaders as JSON."""

    def __init__(self, model: bytes, shaders: dict[str, str], title: str = "Mimika") -> None:
        self.files = read_page_files(title)
        self.files["model.bin"] = (model, "application/octet-stream")
        self.files["shaders.json"] = (json.dumps(shaders).encode(), "application/json")

    def lookup(self, target: str) -> tuple[HTTPStatus, bytes, str]:
        """(status, body, content type) for a request target such as `/face.js?token=...`."""
        path = urlsplit(target).path
        if not path.startswith("/"):
            return HTTPStatus.NOT_FOUND, b"not found\n", "text/plain; charset=utf-8"
        found = self.files.get(path[1:])
        if found is None:
            return HTTPStatus.NOT_FOUND, b"not found\n", "text/plain; charset=utf-8"
        return HTTPStatus.OK, found[0], found[1]
