"""The page's server side is closed: only the package's own files, only its own origin,
only loopback host names when bound to loopback, and the token rules of `serve` on both
the HTTP and the WebSocket side. A real `mimika serve --web` over real sockets, and a real
Chromium for the cross-site page (another origin's script must not drive the face)."""

from __future__ import annotations

import asyncio
import gzip
import http.client
import http.server
import socket
import threading
import time
from urllib.parse import urlsplit

import pytest
import websockets
from serve_process import ServeProcess, get
from web_browser import Browser, need_chromium

TOKEN = "s3cret-token-123"


@pytest.fixture(scope="module")
def server():
    process = ServeProcess("-p", "assistant-headless", "--web")
    try:
        yield process
    finally:
        process.stop()


def test_the_page_and_the_model_are_served_on_the_websocket_port(server) -> None:
    status, body, headers = get(server.url, "/")
    assert status == 200 and b"<canvas" in body and headers["Content-Type"].startswith("text/html")
    assert "default-src 'self'" in headers["Content-Security-Policy"]
    status, body, headers = get(server.url, "/model.bin")
    assert status == 200 and body[:4] == b"MIMK" and headers["Content-Type"] == "application/octet-stream"
    for name in ("app.js", "face.js", "worklet.js", "decoder.js", "page.css", "shaders.json"):
        assert get(server.url, "/" + name)[0] == 200, name


@pytest.mark.parametrize(
    "path",
    [
        "/../pyproject.toml",
        "/%2e%2e/pyproject.toml",
        "/..%2fpyproject.toml",
        "/static/app.js",
        "/plugins/web/glue.py",
        "//etc/passwd",
        "/index.html/../../README.md",
        "/app.js%00.html",
        "/./app.js",
        "/%61pp.js",
        "/C:/Windows/win.ini",
    ],
)
def test_no_path_from_the_url_reaches_the_file_system(server, path: str) -> None:
    status, body, _ = get(server.url, path)
    assert status in (400, 404), (path, status)
    assert b"[project]" not in body and b"root:" not in body


def test_a_name_that_is_not_loopback_is_refused_on_a_loopback_server(server) -> None:
    """DNS rebinding: evil.example resolving to 127.0.0.1 does not make its pages ours."""
    port = urlsplit(server.url).port
    assert get(server.url, "/", {"Host": f"evil.example:{port}"})[0] == 403
    origin = f"http://evil.example:{port}"
    assert asyncio.run(handshake(server.url, origin, host=f"evil.example:{port}")) == 403


async def handshake(url: str, origin: str | None, host: str | None = None) -> int:
    """The HTTP status of a WebSocket handshake with this Origin (101 when let in); with
    `host`, the URL names that host but the socket goes to the server (a rebound name)."""
    headers = {"Origin": origin} if origin else {}
    parts = urlsplit(url)
    target, sock = url, None
    if host:
        target = f"ws://{host}{parts.path}"
        sock = socket.create_connection((parts.hostname, parts.port), timeout=20)
    try:
        async with websockets.connect(target, additional_headers=headers, open_timeout=20, sock=sock) as ws:
            await asyncio.wait_for(ws.recv(), 20)  # `ready`
            return 101
    except websockets.InvalidStatus as exc:
        return exc.response.status_code


def test_the_websocket_lets_in_the_pages_own_origin_and_refuses_others(server) -> None:
    port = urlsplit(server.url).port
    assert asyncio.run(handshake(server.url, f"http://127.0.0.1:{port}")) == 101
    assert asyncio.run(handshake(server.url, None)) == 101  # a program, not a page
    for origin in (
        "http://evil.example",
        f"http://127.0.0.1:{port + 1}",
        "null",
        f"https://127.0.0.1:{port}x",
    ):
        assert asyncio.run(handshake(server.url, origin)) == 403, origin


def test_another_sites_page_in_a_browser_cannot_drive_the_face(server) -> None:
    need_chromium()
    other = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler)
    threading.Thread(target=other.serve_forever, daemon=True).start()
    browser = Browser()
    try:
        browser.open(f"http://127.0.0.1:{other.server_address[1]}/nothing-here")
        browser.js(
            "window.result = 'pending'; const ws = new WebSocket(arguments[0]);"
            "ws.onopen = () => { window.result = 'open'; ws.send(JSON.stringify({type: 'say', text: 'Hacked'})); };"
            "ws.onclose = (e) => { if (window.result === 'pending') window.result = 'refused ' + e.code; };",
            server.url,
        )
        result = browser.wait(lambda: browser.js("return window.result !== 'pending' && window.result"), 30)
        assert result.startswith("refused"), result
    finally:
        browser.close()
        other.shutdown()


def test_the_token_guards_the_model_and_the_websocket_and_the_page_with_it_draws() -> None:
    """The page's code is the package's, public (it loads, then asks for the token); the model,
    the shaders and the socket, what shows and drives this face, need the token."""
    process = ServeProcess("-p", "assistant-headless", "--web", "--token", TOKEN)
    try:
        url = process.url
        for name in ("", "app.js", "mimika-face.js", "face.js", "page.css"):
            assert get(url, "/" + name)[0] == 200, name
        for name in ("model.bin", "shaders.json"):
            assert get(url, "/" + name)[0] == 401, name
            assert get(url, f"/{name}?token={TOKEN}")[0] == 200, name
            assert get(url, "/" + name, {"Authorization": f"Bearer {TOKEN}"})[0] == 200, name
            assert get(url, f"/{name}?token=wrong-token-00")[0] == 401, name
        port = urlsplit(url).port
        assert asyncio.run(handshake(url, f"http://127.0.0.1:{port}")) == 401
        assert asyncio.run(handshake(f"{url}?token={TOKEN}", f"http://127.0.0.1:{port}")) == 101
        assert asyncio.run(handshake(f"{url}?token=wrong-token-00", f"http://127.0.0.1:{port}")) == 401
        need_chromium()
        browser = Browser()
        try:  # the page as the README shows it, http://HOST:PORT/?token=...
            browser.open(url.replace("ws://", "http://") + f"?token={TOKEN}&size=96")
            browser.wait(
                lambda: browser.stats("state") == "connected", 60, "the page to connect with its token"
            )
            browser.open(url.replace("ws://", "http://") + "?size=96")
            failed = browser.wait(
                lambda: browser.stats("state") == "failed" and browser.stats("errors"), 60, "the refusal"
            )
            assert "token" in failed[0]["message"], failed
        finally:
            browser.close()
    finally:
        process.stop()


def test_only_get_and_head_are_answered_and_head_has_no_body(server) -> None:
    for method in ("DELETE", "POST", "PUT", "OPTIONS", "PATCH"):
        status, body, headers = get(server.url, "/", method=method)
        assert status == 405 and headers["Allow"] == "GET, HEAD" and b"<canvas" not in body, method
    status, body, headers = get(server.url, "/model.bin", method="HEAD")
    full = get(server.url, "/model.bin")[1]
    assert status == 200 and body == b"" and int(headers["Content-Length"]) == len(full)


def test_a_second_visit_revalidates_instead_of_downloading_the_model(server) -> None:
    status, body, headers = get(server.url, "/model.bin")
    assert status == 200 and headers["Cache-Control"] == "no-cache" and headers["ETag"]
    status, body, again = get(server.url, "/model.bin", {"If-None-Match": headers["ETag"]})
    assert status == 304 and body == b"" and again["ETag"] == headers["ETag"]
    assert get(server.url, "/model.bin", {"If-None-Match": '"some-other-version"'})[0] == 200


def get_look(url: str, path: str, headers: dict[str, str] | None = None) -> tuple[int, bytes, dict[str, str]]:
    """`get`, asking again after a 503 as the page does (mimika-face.js): a look still being
    built after LOOK_WAIT_S (a busy machine) is "retry", and the build goes on meanwhile."""
    for _ in range(10):
        status, body, answer = get(url, path, headers)
        if status != 503:
            break
        time.sleep(float(answer.get("Retry-After", 2)))
    return status, body, answer


@pytest.mark.timeout(120)  # a look's build takes seconds, more on a busy machine
def test_the_model_in_another_look_is_served_and_a_look_not_offered_is_refused(server) -> None:
    """`/model.bin?hair=none` (the page's Hair picker): another model, revalidated like the
    profile's; a look the animator does not offer is a one-line 400, another site's page may
    not set one building, and no other method builds one."""
    plain = get(server.url, "/model.bin")[2]["ETag"]
    status, body, headers = get_look(server.url, "/model.bin?hair=none")
    assert status == 200 and body[:4] == b"MIMK" and headers["ETag"] != plain
    assert len(body) < len(get(server.url, "/model.bin")[1]), "no hair: a smaller model"
    assert get(server.url, "/model.bin?hair=none", {"If-None-Match": headers["ETag"]})[0] == 304
    assert get(server.url, "/model.bin?hair=short")[2]["ETag"] == plain, "the profile's own look"
    for query, named in (("hair=mohawk", "'mohawk'"), ("identity=seed%2099", "'seed 99'")):
        status, body, _ = get(server.url, f"/model.bin?{query}")
        assert status == 400 and named.encode() in body and body.count(b"\n") == 1, body
    cross = get(server.url, "/model.bin?hair=long", {"Sec-Fetch-Site": "cross-site"})
    assert cross[0] == 403 and b"MIMK" not in cross[1]
    assert get(server.url, "/model.bin?hair=long", method="POST")[0] == 405


def test_the_first_load_is_gzipped_and_under_a_megabyte(server) -> None:
    """Every file the page loads, as a browser asks for it (Accept-Encoding: gzip)."""
    total = 0
    for name in (
        "",
        "app.js",
        "face.js",
        "worklet.js",
        "decoder.js",
        "page.css",
        "shaders.json",
        "model.bin",
        "favicon.svg",
    ):
        status, body, headers = get(server.url, "/" + name, {"Accept-Encoding": "gzip, deflate, br"})
        assert status == 200, name
        if headers.get("Content-Encoding") == "gzip":
            plain = get(server.url, "/" + name)[1]
            assert gzip.decompress(body) == plain and len(body) < len(plain), name
            assert headers["ETag"] != get(server.url, "/" + name)[2]["ETag"], name  # another body
        total += len(body)
    assert get(server.url, "/model.bin", {"Accept-Encoding": "gzip"})[2]["Content-Encoding"] == "gzip"
    assert total <= 1_000_000, total


def test_the_favicon_is_served_and_the_page_links_it(server) -> None:
    status, body, headers = get(server.url, "/favicon.svg")
    assert status == 200 and headers["Content-Type"] == "image/svg+xml" and body.startswith(b"<svg")
    assert get(server.url, "/favicon.ico")[0] == 200  # asked for by browsers on their own
    assert b'rel="icon" href="favicon.svg"' in get(server.url, "/")[1]


def test_the_page_may_connect_only_to_its_own_server(server) -> None:
    port = urlsplit(server.url).port
    policy = get(server.url, "/")[2]["Content-Security-Policy"]
    connect = next(p for p in policy.split(";") if p.strip().startswith("connect-src")).split()[1:]
    assert connect == ["'self'", f"ws://127.0.0.1:{port}", f"wss://127.0.0.1:{port}"], policy
    odd = get(server.url, "/", {"Host": "localhost:1 ws://evil.example"})[2]  # no host name: no socket
    assert (
        "evil" not in odd["Content-Security-Policy"]
        and "default-src 'none'" in odd["Content-Security-Policy"]
    )


def test_refused_hosts_and_origins_are_logged_once_each() -> None:
    process = ServeProcess("-p", "assistant-headless", "--web")
    try:
        port = urlsplit(process.url).port
        for _ in range(3):
            assert asyncio.run(handshake(process.url, "http://evil.example")) == 403
            assert get(process.url, "/", {"Host": f"rebound.example:{port}"})[0] == 403
        assert asyncio.run(handshake(process.url, "http://other.example")) == 403
    finally:
        _, log = process.stop()
    assert log.count("origin http://evil.example") == 1, log
    assert log.count("origin http://other.example") == 1, log
    assert log.count(f"host rebound.example:{port}") == 1, log
