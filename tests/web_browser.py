"""A real headless Chromium (Debian's chromium + chromium-driver, through selenium) for the
web page tests, and the offline GL picture of the same pose to compare its face with.

Skips where Chromium, its driver or selenium is missing, except under CI=true, where the
tests must run (tools/system_deps.sh installs them).
"""

from __future__ import annotations

import base64
import io
import json
import re
import shutil
import tempfile
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np
from ci import missing as absent
from waiting import wait_until

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DRIVER = shutil.which("chromedriver")

FLAGS = (
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",  # WebGL2 in software (checked: SwiftShader gives WebGL 2.0 here)
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--autoplay-policy=no-user-gesture-required",  # stands in for the click (the page says so)
    "--disable-background-timer-throttling",
    "--disable-renderer-backgrounding",
)


def need_chromium() -> None:
    """Skip without Chromium, its driver or selenium (fail under CI)."""
    missing = [name for name, found in (("chromium", CHROMIUM), ("chromedriver", DRIVER)) if not found]
    try:
        import selenium  # noqa: F401
    except ImportError:
        missing.append("selenium (pip install mimika[test])")
    if missing:
        absent(f"the web page tests need {', '.join(missing)} (run tools/system_deps.sh)")


PAGE_STATE = (
    "window.mimika && {state: mimika.state, errors: mimika.errors, drawn: mimika.drawn, fades: mimika.fades}"
)
"""What a page wait that runs out prints of the page (an expression; the Chromium and the
Firefox drivers' waits both)."""


class Browser:
    """One headless Chromium with a fresh profile; `page(url)` opens a tab on it."""

    def __init__(self, width: int = 800, height: int = 900, flags: tuple[str, ...] = ()) -> None:
        need_chromium()
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service

        self.profile = tempfile.mkdtemp(prefix="mimika-chromium-")
        options = webdriver.ChromeOptions()
        options.binary_location = CHROMIUM or ""
        for flag in (*FLAGS, *flags, f"--user-data-dir={self.profile}", f"--window-size={width},{height}"):
            options.add_argument(flag)
        options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
        self.driver = webdriver.Chrome(service=Service(DRIVER or ""), options=options)
        self.driver.set_script_timeout(30)

    def open(self, url: str) -> None:
        self.driver.get(url)

    def js(self, script: str, *args: Any) -> Any:
        return self.driver.execute_script(script, *args)

    def value(self, expression: str) -> Any:
        """The value of a script expression, as web_firefox.Firefox.value gives it."""
        return self.js(f"return {expression}")

    def wait(self, condition: Callable[[], Any], timeout: float = 60.0, what: str = "the page") -> Any:
        """Poll until `condition()` is truthy; fails with the page's state and console."""
        return wait_until(
            condition,
            timeout,
            what,
            lambda: f"{self.js('return ' + PAGE_STATE)}; console: {self.console()[-10:]}",
        )

    def stats(self, key: str) -> Any:
        return self.value(f"window.mimika && window.mimika.{key}")

    def console(self) -> list[str]:
        return [entry["message"] for entry in self.driver.get_log("browser")]

    def canvas(self) -> np.ndarray:
        """The face canvas as RGB uint8 (its drawing buffer, page chrome excluded)."""
        from PIL import Image

        data = self.js("return document.getElementById('face').toDataURL('image/png')")
        with Image.open(io.BytesIO(base64.b64decode(data.split(",", 1)[1]))) as image:
            return np.asarray(image.convert("RGB"))

    def close(self) -> None:
        try:
            self.driver.quit()
        finally:
            shutil.rmtree(self.profile, ignore_errors=True)


class Page(Protocol):
    """What the helpers below ask of a browser on the page: Browser here, or web_firefox.Firefox."""

    def open(self, url: str) -> None: ...

    def value(self, expression: str) -> Any: ...

    def stats(self, key: str) -> Any: ...

    def wait(self, condition: Callable[[], Any], timeout: float = 60.0, what: str = "the page") -> Any: ...


def wait_drawn(browser: Page, frames: int = 3) -> None:
    """The face is drawn: the model loaded and `frames` more frames drawn after now."""
    browser.wait(lambda: browser.stats("drawn"), what="the first drawn frame")
    start = browser.stats("drawn")
    browser.wait(lambda: browser.stats("drawn") >= start + frames, what="frames to be drawn")


def open_page(browser: Page, url: str, size: int) -> None:
    """The page of the server at ws `url`, `size` pixels, autoplaying: drawn and connected."""
    browser.open(url.replace("ws://", "http://") + f"?size={size}&autoplay")
    wait_drawn(browser)
    browser.wait(lambda: browser.stats("state") == "connected", 120, "the connection")


def wait_heard(
    browser: Page, time: float, timeout: float = 60.0, what: str = "the speech to be heard"
) -> None:
    """The page has drawn a frame once media `time` (s) was heard (the worklet's report)."""
    browser.wait(lambda: (browser.stats("frames.at(-1)") or {}).get("heard", 0) > time, timeout, what)


def hear_each(browser: Page, texts: list[str], timeout: float = 120.0) -> list[dict[str, Any]]:
    """Say each text in turn and wait until its last word is heard. For each: the samples the
    page's worklet was given and played meanwhile (`received`, `heard`) and the frames drawn
    while speech was audible (`audible`: the page's mimika.frames, media times in seconds)."""
    said = []
    for text in texts:
        before = browser.value("window.mimikaAudioLast()") or {"received": 0, "heard": 0}
        browser.value(
            f"void (mimika.frames = [], mimika.words = [], mimikaSend({{type: 'say', text: {json.dumps(text)}}}))"
        )
        count = len(re.sub(r"\[[^\]]*\]", "", text).split())  # the words, not the emotion markers
        words = browser.wait(lambda c=count: len(browser.stats("words")) >= c and browser.stats("words"),
                             timeout, "every word's caption")  # fmt: skip
        wait_heard(browser, words[-1]["end"], timeout, "the last word to be heard")
        after = browser.value("window.mimikaAudioLast()")
        frames = browser.stats("frames")
        said.append({"received": after["received"] - before["received"], "heard": after["heard"] - before["heard"],
                     "audible": [f for f in frames if f["audible"]]})  # fmt: skip
    return said


def offline_image(
    profile: str, overrides: list[str], weights: dict[str, float], size: int
) -> tuple[np.ndarray, list[float]]:
    """The GL renderer's picture (offscreen, EGL) of the profile's head posed by `weights`,
    and the page's frame numbers for the same weights."""
    from mimika.pipeline.plugins import load_registry
    from mimika.pipeline.runner import build_pipeline
    from mimika.plugins.gl.camera import ViewConfig
    from mimika.plugins.gl.offscreen import Offscreen

    pipeline = build_pipeline(profile, overrides, load_registry())
    try:
        animator = pipeline.animator
        neutral = animator.mesh_at(0.0)  # no track: the neutral face, the first frame of a run
        animator.weights_at = lambda time: dict(weights)  # a fixed pose instead of a track
        mesh = animator.mesh_at(0.0)
        renderer = pipeline.renderer.config
        view = {"antialias": "none"} if "antialias" in ViewConfig.model_fields else {}  # as the window
        config = ViewConfig(size=(size, size), samples=0, camera=renderer.camera, lights=renderer.lights,
                            background=renderer.background, **view)  # fmt: skip
        offscreen = Offscreen(animator.topology(), config)
        try:
            offscreen.render(neutral)  # occlusion is baked from the first frame drawn
            image = offscreen.image(mesh)
        finally:
            offscreen.release()
        values = [float(v) for v in animator.gpu_frame(weights)]
    finally:
        pipeline.close()
    return image, values


BLOCK = 16
"""Pixels a side of the squares whose worst mean difference `compare` reports."""


def compare(page: np.ndarray, offline: np.ndarray) -> dict[str, float]:
    """Mean absolute difference (0-255), the share of pixels off by more than 24 in a channel,
    and the mean difference in the worst BLOCK-pixel square (a small part drawn wrong, an eye
    looking the other way, is lost in the whole picture's mean)."""
    diff = np.abs(page.astype(np.int16) - offline.astype(np.int16))
    h, w = (diff.shape[0] // BLOCK) * BLOCK, (diff.shape[1] // BLOCK) * BLOCK
    blocks = diff[:h, :w].reshape(h // BLOCK, BLOCK, w // BLOCK, BLOCK, -1).mean(axis=(1, 3, 4))
    return {
        "mean": float(diff.mean()),
        "far": float((diff.max(axis=2) > 24).mean()),
        "block": float(blocks.max()),
    }


def save_side_by_side(page: np.ndarray, offline: np.ndarray, path: str) -> None:
    from PIL import Image

    diff = np.clip(np.abs(page.astype(np.int16) - offline.astype(np.int16)) * 4, 0, 255).astype(np.uint8)
    Image.fromarray(np.concatenate([page, offline, diff], axis=1)).save(path)


BUSY_SENTENCES = [
    "The first sentence goes out while the machine is busy.",
    "A second one follows it, with no pause to catch up.",
    "And the third one ends the test.",
]
"""What the busy-machine tests say beside two CPU hogs, in either browser."""


def assert_every_utterance_heard(texts: list[str], said: list[dict]) -> np.ndarray:
    """Each of `texts` heard (`said`: hear_each's), if not every sample: with a third hog here
    4-6% of a first sentence went missing in Chromium, beside a second suite up to 20%
    (test_web_busy_machine.py's stall test holds all of it); docs/web.md, "Playout". The
    drawn minus heard offsets (s) of the audible frames, which must be a few."""
    for text, one in zip(texts, said, strict=True):
        assert one["received"] > 0 and one["heard"] >= 0.75 * one["received"], (
            f"{text!r}: played {one['heard']} of {one['received']} samples"
        )
    offsets = np.abs([f["drawn"] - f["heard"] for one in said for f in one["audible"]])
    assert len(offsets) >= 6, f"only {len(offsets)} frames drawn while the {len(texts)} sentences were heard"
    return offsets
