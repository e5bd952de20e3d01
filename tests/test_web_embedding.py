"""A developer's page on another origin embeds the face: it imports the module the server
serves (/mimika-face.js), attaches it to its own canvas, speaks and gets the events, with
the server's --allow-origin naming that origin (CORS for it alone). docs/embed-example.html
is that page, served here from another loopback port. A real server and headless Chromium."""

from __future__ import annotations

import functools
import http.server
import threading

import budgets
import pytest
from conftest import ROOT
from serve_process import ServeProcess, get
from web_browser import Browser, need_chromium

pytestmark = budgets.BROWSER


class Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args) -> None:
        pass


@pytest.fixture(scope="module")
def sites():
    """(the face's server, the developer's page origin) with that origin allowed."""
    need_chromium()
    handler = functools.partial(Quiet, directory=str(ROOT / "docs"))
    other = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=other.serve_forever, daemon=True).start()
    origin = f"http://127.0.0.1:{other.server_address[1]}"
    server = ServeProcess("-p", "assistant-headless", "--web", "--allow-origin", origin)
    try:
        yield server, origin
    finally:
        server.stop()
        other.shutdown()


def test_only_the_allowed_origin_gets_cors_headers(sites) -> None:
    server, origin = sites
    for name in ("mimika-face.js", "face.js", "worklet.js", "model.bin", "shaders.json"):
        headers = get(server.url, "/" + name, {"Origin": origin})[2]
        assert headers["Access-Control-Allow-Origin"] == origin, name
        assert "Origin" in headers["Vary"], name
        assert (
            "Access-Control-Allow-Origin"
            not in get(server.url, "/" + name, {"Origin": "http://evil.example"})[2]
        )


def test_a_page_on_another_origin_embeds_the_face_speaks_and_gets_its_events(sites) -> None:
    server, origin = sites
    browser = Browser()
    try:
        served = server.url.replace("ws://", "http://").rstrip("/")
        browser.open(f"{origin}/embed-example.html?server={served}&autoplay")
        browser.wait(lambda: browser.js("return window.embedded && window.embedded.stats.state") == "connected", 60,
                     "the embedded face to connect")  # fmt: skip
        browser.wait(lambda: browser.js("return window.embedded.stats.drawn") >= 3, 60, "frames drawn")
        browser.js("window.embedded.say('Hello from another page.')")
        finished = browser.wait(lambda: any(e["type"] == "finished" for e in browser.js("return window.events")), 60,
                                "the utterance to finish")  # fmt: skip
        assert finished

        def spoken_words() -> list[str]:
            return [e["detail"]["text"] for e in browser.js("return window.events") if e["type"] == "spoken"]

        # "finished" is the server's (its clock); "spoken" the page's, as it hears each word,
        # which on a loaded machine comes later: once, only "Hello" had been heard by then
        browser.wait(lambda: len(spoken_words()) >= 4, 30, "every word to be heard")
        events = browser.js("return window.events")
        types = [e["type"] for e in events]
        assert types.index("ready") < types.index("started") < types.index("finished"), types
        words = [e["detail"]["text"] for e in events if e["type"] == "word"]
        spoken = [e["detail"]["text"] for e in events if e["type"] == "spoken"]
        assert words == ["Hello", "from", "another", "page"] and spoken == words, events
        played = browser.js("return window.embedded.audio.last")  # the worklet's counts
        # heard on the embedding page (how much of it a loaded machine keeps is
        # test_web_busy_machine's; here a run beside a second suite kept 80%)
        assert played["received"] > 0 and played["heard"] >= 0.5 * played["received"], played
        heard = browser.js("return window.embedded.stats.frames.filter(f => f.audible).length")
        assert heard >= 1, "no frame drawn while the speech was heard on the embedding page"
        lit = browser.js(
            "const c = document.getElementById('face'); const gl = c.getContext('webgl2');"
            "const px = new Uint8Array(4 * c.width * c.height);"
            "gl.readPixels(0, 0, c.width, c.height, gl.RGBA, gl.UNSIGNED_BYTE, px);"
            "let n = 0; for (let i = 0; i < px.length; i += 4) if (px[i] > 120) n++; return n / (c.width * c.height);"
        )
        assert lit > 0.1, f"the face covers {lit:.0%} of the embedding page's canvas"
    finally:
        browser.close()


def test_a_page_on_an_origin_not_allowed_cannot_load_the_module(sites) -> None:
    server, _ = sites
    browser = Browser()
    try:
        browser.open(server.url.replace("ws://", "http://") + "nothing-here")  # the server's own origin
        browser.open("data:text/html,<p>other</p>")
        result = browser.js(
            "return import(arguments[0]).then(() => 'loaded', (e) => 'refused: ' + e)",
            server.url.replace("ws://", "http://") + "mimika-face.js",
        )
        assert result.startswith("refused"), result
    finally:
        browser.close()
