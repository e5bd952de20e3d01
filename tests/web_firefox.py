"""A real headless Firefox for the web page tests, driven over WebDriver BiDi (Firefox's own
remote protocol, so no geckodriver is needed): navigate and evaluate scripts.

Skips where Firefox is missing, except under CI=true (tools/system_deps.sh installs
Debian's firefox-esr).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import re
import shutil
import subprocess
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import websockets
from ci import missing
from pulse_server import PulseServer, require_pulse
from waiting import wait_until
from web_browser import PAGE_STATE
from xvfb_server import xvfb

FIREFOX = shutil.which("firefox-esr") or shutil.which("firefox")

PREFS = {
    "media.autoplay.default": 0,  # allowed: stands in for the click a person gives
    "media.autoplay.blocking_policy": 0,
    "app.update.enabled": False,
    "browser.shell.checkDefaultBrowser": False,
    "datareporting.policy.dataSubmissionEnabled": False,
    "toolkit.telemetry.enabled": False,
    "network.connectivity-service.enabled": False,
    "network.captive-portal-service.enabled": False,
    "browser.safebrowsing.malware.enabled": False,
    "browser.safebrowsing.phishing.enabled": False,
    "extensions.update.enabled": False,
    "webgl.force-enabled": True,
    "webgl.out-of-process": False,
    "gfx.x11-egl.force-enabled": True,
}


REPLY_SECONDS = 120
"""How long one remote call may wait for Firefox's answer once its first sound is behind it."""

FIRST_SOUND_SECONDS = 60
"""How long a fresh Firefox may take from its start to its first sound heard before it is
given up for another (`warm_firefox`). Why: with both cores saturated (two test workers, or
CPU hogs beside them), about one Firefox start in ten answers nothing right after the page's
first sound, for 150 s to more than 300 s. The page's thread waits there on the audio server
thread of Firefox's main process (AudioIPC), which waits on the lock of its PulseAudio
client's main loop: Firefox's stall, not the page's (Chromium shows none), and only at a
start's first sound. A start takes 10-25 s to its first sound on a loaded 2-core machine."""

FIRST_REPLY_SECONDS = 45
"""How long one remote call may wait for a fresh Firefox's answer, before its first sound."""

STARTS = 5
"""Fresh starts `warm_firefox` tries. Three stalled in a row once, in a fresh clone's suite
beside two CPU hogs with SIGINT ignored (each given up after 48 s): the stall is likelier
than one start in ten there."""


def need_firefox() -> None:
    if FIREFOX is None:
        missing("the Firefox page tests need firefox (run tools/system_deps.sh)")


class Firefox:
    """One headless Firefox with a fresh profile; `open(url)`, `js(expression)`."""

    def __init__(self, width: int = 800, height: int = 900, display: str | None = None) -> None:
        need_firefox()
        self.profile = tempfile.mkdtemp(prefix="mimika-firefox-")
        with open(os.path.join(self.profile, "user.js"), "w", encoding="utf-8") as prefs:
            for key, value in PREFS.items():
                prefs.write(f"user_pref({json.dumps(key)}, {json.dumps(value)});\n")
        # headless Firefox finds no GL driver here (WebGL off); under an X server (Xvfb) it
        # draws WebGL2 through Mesa's llvmpipe
        mode = ["--headless"] if display is None else []
        env = {**os.environ, **({"DISPLAY": display} if display else {})}
        self.process = subprocess.Popen(
            [FIREFOX or "firefox", *mode, "--no-remote", "--profile", self.profile,
             "--remote-debugging-port", "0", f"--width={width}", f"--height={height}"],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env,
        )  # fmt: skip
        assert self.process.stderr is not None
        url = None
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            line = self.process.stderr.readline()
            found = re.search(r"WebDriver BiDi listening on (ws://\S+)", line)
            if found:
                url = found.group(1)
                break
            if not line and self.process.poll() is not None:
                break
        if url is None:
            self.close()
            raise AssertionError("Firefox did not open its remote protocol")
        threading.Thread(target=lambda: [None for _ in self.process.stderr or []], daemon=True).start()
        self.loop = asyncio.new_event_loop()
        self.ws = self.loop.run_until_complete(
            websockets.connect(url.rstrip("/") + "/session", max_size=2**24)
        )
        self.next_id = 0
        self.reply_seconds: float = REPLY_SECONDS
        self.call("session.new", {"capabilities": {}})
        self.context = self.call("browsingContext.getTree", {})["contexts"][0]["context"]

    def call(self, method: str, params: dict[str, Any]) -> Any:
        self.next_id += 1
        ident = self.next_id

        async def roundtrip() -> Any:
            await self.ws.send(json.dumps({"id": ident, "method": method, "params": params}))
            while True:
                message = json.loads(await asyncio.wait_for(self.ws.recv(), self.reply_seconds))
                if message.get("id") == ident:
                    if message.get("type") == "error":
                        raise AssertionError(f"{method}: {message.get('error')}: {message.get('message')}")
                    return message["result"]

        return self.loop.run_until_complete(roundtrip())

    def open(self, url: str) -> None:
        self.call("browsingContext.navigate", {"context": self.context, "url": url, "wait": "complete"})

    def js(self, expression: str) -> Any:
        """The value of a script expression, as JSON (the page makes it with JSON.stringify)."""
        result = self.call(
            "script.evaluate",
            {
                "expression": f"JSON.stringify({expression})",
                "target": {"context": self.context},
                "awaitPromise": False,
            },
        )
        if result.get("type") == "exception":
            raise AssertionError(f"script failed: {result['exceptionDetails'].get('text')}")
        value = result["result"].get("value")
        return None if value is None else json.loads(value)

    value = js  # the name web_browser.Browser gives it, for code that drives either browser

    def stats(self, key: str) -> Any:
        return self.js(f"window.mimika && window.mimika.{key}")

    def wait(self, condition: Callable[[], Any], timeout: float = 60.0, what: str = "the page") -> Any:
        return wait_until(condition, timeout, what, lambda: str(self.js(PAGE_STATE)))

    def close(self) -> None:
        try:
            if getattr(self, "ws", None) is not None:
                self.loop.run_until_complete(self.ws.close())
                self.loop.close()
        finally:
            self.process.terminate()
            try:
                self.process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.process.kill()
            shutil.rmtree(self.profile, ignore_errors=True)


@contextlib.contextmanager
def firefox_with_sound() -> Iterator[Firefox]:
    """Firefox in a private Xvfb (headless Firefox finds no GL driver here; under X it draws
    WebGL2 through Mesa's llvmpipe) with a private PulseAudio null sink as its sound card
    (Firefox's AudioContext runs only on an audio device)."""
    need_firefox()
    require_pulse()
    with xvfb() as display:
        pulse = PulseServer().start()
        try:
            browser = Firefox(display=display)
            try:
                yield browser
            finally:
                browser.close()
        finally:
            pulse.stop()


@contextlib.contextmanager
def warm_firefox(warm_up: Callable[[Firefox], None]) -> Iterator[Firefox]:
    """`firefox_with_sound` past its first sound (`warm_up` opens the page and plays one,
    within FIRST_SOUND_SECONDS): a start that stalls there is closed and a fresh one begun, up to
    STARTS (the stall is Firefox's, at a start's first sound only: FIRST_SOUND_SECONDS)."""
    for start in range(1, STARTS + 1):
        with contextlib.ExitStack() as stack:
            browser = stack.enter_context(firefox_with_sound())
            browser.reply_seconds = FIRST_REPLY_SECONDS
            began = time.monotonic()
            try:
                warm_up(browser)
            except (TimeoutError, AssertionError) as stall:
                if start == STARTS:
                    raise
                print(f"Firefox start {start} stalled before its first sound ({stall!r} after "
                      f"{time.monotonic() - began:.0f} s); starting a fresh one")  # fmt: skip
                continue
            browser.reply_seconds = REPLY_SECONDS
            yield browser
            return
