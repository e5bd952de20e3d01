"""Speech on the page: audio and face on the browser's audio clock, captions, interrupt.

A real `mimika serve --web` (espeak, the web sink paced by the wall clock) and a real
headless Chromium: the page plays the audio through its AudioWorklet and records, for
every frame it draws, the media time it posed and the media time the worklet says was
being heard once the frame was drawn (app.js). Autoplay is allowed by a flag, which
stands in for the click a person gives (the page says so).
"""

from __future__ import annotations

import itertools

import budgets
import numpy as np
import pytest
from serve_process import ServeProcess
from web_browser import Browser, need_chromium, wait_drawn, wait_heard

pytestmark = budgets.BROWSER

SENTENCE = "Hello! [joy] Peter picked a peck of pickled peppers, and then he walked home."
WORDS = [
    "Hello",
    "Peter",
    "picked",
    "a",
    "peck",
    "of",
    "pickled",
    "peppers",
    "and",
    "then",
    "he",
    "walked",
    "home",
]


@pytest.fixture(scope="module", params=["pcm", "opus"])
def page(request):
    """The page, its audio sent as 16-bit PCM or as Opus (decoded in a worker)."""
    need_chromium()
    server = ServeProcess("-p", "assistant-headless", "--web", "--set", f"audio.codec={request.param}")
    browser = Browser()
    try:
        browser.open(server.url.replace("ws://", "http://") + "?size=320&autoplay")
        wait_drawn(browser)
        browser.wait(lambda: browser.stats("state") == "connected", what="the connection")
        warm_up(browser)
        yield browser
    finally:
        browser.close()
        server.stop()


def warm_up(browser: Browser) -> None:
    """One sentence heard to its end first: the AudioContext starts, and on a loaded machine
    the page learns how far behind the server it must play for captions to arrive in time."""
    say(browser, "Hello there, this is a first sentence to warm up.")
    browser.wait(lambda: len(browser.stats("words")) >= 9, 40, "the warm-up's words")
    end = browser.stats("words")[-1]["end"]
    wait_heard(browser, end + 0.3, 40, "the warm-up to be heard")


def say(browser: Browser, text: str) -> None:
    browser.js("mimikaSend({type: 'say', text: arguments[0]})", text)


def test_speech_plays_in_sync_and_captions_arrive_with_their_words(page: Browser) -> None:
    page.js("mimika.frames = []; mimika.words = []")
    say(page, SENTENCE)
    page.wait(lambda: page.stats("audioRunning"), 30, "the AudioContext to run")
    page.wait(lambda: len(page.stats("words")) >= len(WORDS), 40, "every word's caption")
    heard_end = page.stats("words")[-1]["end"]
    wait_heard(page, heard_end, 40, "the last word to be heard")
    frames = [f for f in page.stats("frames") if f["audible"]]
    assert len(frames) >= 10, f"only {len(frames)} frames drawn while speech was heard"
    offsets = np.array([f["drawn"] - f["heard"] for f in frames])
    p95 = float(np.percentile(np.abs(offsets), 95))
    assert p95 <= 0.020, f"drawn minus heard: p95 {p95 * 1000:.1f} ms over {len(frames)} frames"
    words = page.stats("words")
    assert [w["text"] for w in words] == WORDS
    # each caption is on the page before any frame drawn while its word is heard (a page
    # stalled past the word draws no frame of it either: seen here under load), in time
    # order, and is highlighted while it is heard (a word shorter than a frame can fall
    # between two)
    drawn = page.stats("frames")
    late = [w for w in words if any(f["at"] < w["at"] and w["time"] <= f["heard"] < w["end"] for f in drawn)]
    assert not late, late
    assert all(a["time"] < b["time"] for a, b in itertools.pairwise(words))
    # and highlighted while it is heard, wherever the page drew a frame in that time (a page
    # that drew none, stalled under load, could not show it)
    drawn_in = [w for w in words if any(w["time"] <= f["heard"] < w["end"] for f in drawn)]
    shown = [w for w in drawn_in if w.get("shownAt") is not None and w["time"] <= w["shownAt"] < w["end"]]
    assert len(drawn_in) >= len(words) // 2 and len(shown) >= 0.8 * len(drawn_in), words
    assert page.js("return document.querySelectorAll('#caption span').length") == len(WORDS)


def test_an_interrupt_fades_within_30_ms_of_reaching_the_page(page: Browser) -> None:
    say(page, "This is a long sentence that the listener will interrupt before it can be finished at all.")
    page.wait(lambda: page.js("return window.mimika.frames.length && window.mimika.frames.at(-1).audible"), 30,
              "speech to be heard")  # fmt: skip
    page.js("window.mimika.fades = []; mimikaSend({type: 'interrupt'})")
    fade = page.wait(lambda: (page.stats("fades") or [{}])[0].get("silentAfter") is not None and page.stats("fades")[0],
                     10, "the fade")  # fmt: skip
    # the page's output is silent within 30 ms (the worklet's ramp ends 20 ms after the message
    # reached the page, shortened by the time it took to reach the audio thread, never below
    # 5 ms), measured by the first render quantum it played silent; the device plays it its
    # output latency later (headless Chromium's fake output reports 32 ms; docs/web.md)
    quantum = fade["quantum"]
    assert fade["silentAfter"] - 1e-3 <= fade["silentAt"] <= fade["silentAfter"] + quantum + 1e-3, fade
    assert fade["silentAt"] <= 0.030, fade
    assert fade["startsAfter"] >= 0.0 and fade["silentAfter"] - fade["startsAfter"] >= 0.005 - 1e-4, fade
    assert fade["heardSilentAfter"] == pytest.approx(fade["silentAfter"] + fade["outputLatency"], abs=1e-3)
    page.wait(lambda: page.js("const f = window.mimika.frames.at(-1); return f && !f.audible"), 5,
              "silence after the fade")  # fmt: skip
    # and speech after it is heard aloud (the fade's ramp, left in place, once played it as zeros)
    page.js("window.mimika.peak = 0")
    say(page, "Now I speak again.")
    page.wait(lambda: page.stats("peak") > 0.05, 30, f"sound after the interrupt (peak {page.stats('peak')})")


def test_without_a_click_the_page_asks_for_one_and_the_click_starts_the_sound() -> None:
    """The page never starts its AudioContext by itself (browsers refuse without a gesture);
    it says so on a button, and a click on it starts the sound."""
    need_chromium()
    server = ServeProcess("-p", "assistant-headless", "--web")
    browser = Browser()
    try:
        browser.open(server.url.replace("ws://", "http://") + "?size=160")
        wait_drawn(browser)
        browser.wait(lambda: browser.stats("state") == "connected", what="the connection")
        button = browser.driver.find_element("id", "start")
        assert button.is_displayed() and "click" in button.text.lower()
        assert "click" in browser.js("return document.getElementById('state').textContent")
        say(browser, "Hello there, can you hear me?")
        browser.wait(lambda: browser.stats("bytes")["audio"] > 0, 30, "audio to arrive")
        assert not browser.stats("audioRunning")
        button.click()
        browser.wait(lambda: browser.stats("audioRunning"), 30, "the click to start the sound")
        browser.wait(lambda: not button.is_displayed(), 10, "the button to go")
    finally:
        browser.close()
        server.stop()
