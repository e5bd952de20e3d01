"""Speech survives a busy machine: with two CPU hogs beside a real `mimika serve --web` and
headless Chromium on this 2-core machine (Firefox's is in tests/test_web_firefox.py, on its
warm page), every utterance is heard (late audio is played, the
playout delay grows as far as it must: worklet.js) and the face keeps to the heard sample.
The resyncs the page made are its `mimika.resyncs` (docs/web.md, "Playout")."""

from __future__ import annotations

import numpy as np
import pytest
from cpu_hogs import cpu_hogs
from serve_process import ServeProcess
from web_browser import (
    BUSY_SENTENCES,
    Browser,
    assert_every_utterance_heard,
    hear_each,
    need_chromium,
    open_page,
    wait_drawn,
    wait_heard,
)

pytestmark = [pytest.mark.timeout(300), pytest.mark.slow]


@pytest.fixture
def hogs():
    with cpu_hogs(2, seconds=400):
        yield


def test_every_utterance_is_heard_under_two_cpu_hogs(hogs) -> None:
    need_chromium()
    server = ServeProcess("-p", "assistant-headless", "--web", timeout=120)
    browser = Browser()
    try:
        open_page(browser, server.url, 160)
        said, resyncs = hear_each(browser, BUSY_SENTENCES), browser.stats("resyncs")
    finally:
        browser.close()
        server.stop()
    offsets = assert_every_utterance_heard(BUSY_SENTENCES, said)
    # the face keeps to the heard sample on the frames the loaded page found time to draw:
    # the median (p95 is tools/bench_web.py --only sync's figure: 3.5 ms under two hogs;
    # beside a second suite as well, a starved page drew frames seconds behind at times)
    median = float(np.median(offsets))
    print(f"drawn - heard median {median * 1000:.1f} ms over {len(offsets)} frames; resyncs {resyncs}")
    assert median <= 0.020, f"drawn minus heard: median {median * 1000:.1f} ms; resyncs {resyncs}"


def test_audio_that_comes_late_is_played_not_dropped() -> None:
    """The page's main thread stalls for 3 s while speech arrives (a long task: a busy
    laptop): the PCM it hands the worklet comes after its time, later than the 1 s the
    delay used to stop growing at. All of it is played, the delay grows by about the
    stall, and the face follows the sample heard."""
    need_chromium()
    server = ServeProcess("-p", "assistant-headless", "--web", "--set", "audio.codec=pcm")
    browser = Browser()
    try:
        browser.open(server.url.replace("ws://", "http://") + "?size=160&autoplay")
        wait_drawn(browser)
        browser.wait(lambda: browser.stats("state") == "connected", 60, "the connection")
        say_and_hear(browser, "Hello there, this is a first sentence to warm up.")
        before = browser.js("return window.mimikaAudioLast()")
        delay = browser.stats("delay") or 0.25
        browser.js(
            "mimika.frames = []; mimika.words = []; mimikaSend({type: 'say', text: arguments[0]})", STALLED
        )
        browser.wait(lambda: browser.stats("words"), 30, "the first word")
        browser.js("const t = performance.now(); while (performance.now() - t < 3000) {}")  # the stall
        say_and_hear(browser, None)
        after = browser.js("return window.mimikaAudioLast()")
        received, heard = after["received"] - before["received"], after["heard"] - before["heard"]
        resyncs = browser.stats("resyncs")
        assert heard >= 0.99 * received, f"played {heard} of {received} samples; resyncs {resyncs}"
        assert any(r["kind"] == "grow" for r in resyncs), resyncs  # the worklet kept late audio
        assert 1.0 <= browser.stats("delay") - delay <= 5.0, resyncs  # about the stall, not without bound
        # the face follows the heard sample; right after the stall it can wait for its frames,
        # which come behind that audio on the socket (a loaded page works through the backlog)
        audible = [f for f in browser.stats("frames") if f["audible"]]
        offsets = np.abs([f["drawn"] - f["heard"] for f in audible])
        assert len(audible) >= 5, f"only {len(audible)} frames drawn while the sentence was heard"
        assert float(np.median(offsets)) <= 0.020, offsets
    finally:
        browser.close()
        server.stop()


STALLED = "This sentence reaches a page whose main thread is stalled, and every word of it is heard."


def say_and_hear(browser: Browser, text: str | None) -> None:
    """Say `text` (None: what was said already) and wait until its last word has been heard."""
    if text is not None:
        browser.js("mimika.words = []; mimikaSend({type: 'say', text: arguments[0]})", text)
        count = len(text.split())
    else:
        count = len(STALLED.split())
    words = browser.wait(
        lambda: len(browser.stats("words")) >= count and browser.stats("words"), 60, "the captions"
    )
    end = words[-1]["end"]
    wait_heard(browser, end + 0.2, 60, "the last word to be heard")
