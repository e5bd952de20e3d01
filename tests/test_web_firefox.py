"""The page in Firefox too: it draws the face as the GL renderer does, plays speech in sync on
its audio clock, shows the captions, fades on an interrupt, and hears every sentence in sync
beside two CPU hogs.

Real parts: `mimika serve --web`, Debian's firefox-esr over WebDriver BiDi, in a private
Xvfb (headless Firefox finds no GL driver here; under X it draws WebGL2 through Mesa's
llvmpipe) with a private PulseAudio null sink as its sound card (Firefox's AudioContext
runs only on an audio device). Skips without them, except under CI=true.
"""

from __future__ import annotations

import base64
import io
import time

import budgets
import numpy as np
import pytest
from cpu_hogs import cpu_hogs
from serve_process import ServeProcess
from web_browser import (
    BUSY_SENTENCES,
    assert_every_utterance_heard,
    compare,
    hear_each,
    offline_image,
    wait_heard,
)
from web_firefox import FIRST_SOUND_SECONDS, Firefox, warm_firefox

pytestmark = budgets.FIREFOX

SIZE = 320


def warm_up(browser: Firefox, url: str) -> None:
    """The page drawn and connected, and one sentence heard (from it the page learns how far
    behind the server to play), all within FIRST_SOUND_SECONDS."""
    deadline = time.monotonic() + FIRST_SOUND_SECONDS

    def left() -> float:
        return max(1.0, deadline - time.monotonic())

    browser.open(url.replace("ws://", "http://") + f"?size={SIZE}&autoplay")
    browser.wait(lambda: browser.js("window.mimika && mimika.drawn > 3 && mimika.state === 'connected'"),
                 left(), "the face and the connection")  # fmt: skip
    browser.js("mimikaSend({type: 'say', text: 'Hello there, this is a first sentence to warm up.'})")
    browser.wait(lambda: browser.js("mimika.words.length") >= 9, left(), "the warm-up's words")
    end = browser.js("mimika.words.at(-1).end")
    wait_heard(browser, end + 0.3, left(), "the warm-up to be heard")


@pytest.fixture(scope="module", params=["pcm", "opus"])
def firefox(request):
    """Firefox on the page, its audio sent as 16-bit PCM or as Opus (decoded in a worker)."""
    server = ServeProcess("-p", "assistant-headless", "--web", "--set", f"audio.codec={request.param}")
    try:
        with warm_firefox(lambda browser: warm_up(browser, server.url)) as browser:
            yield browser
    finally:
        server.stop()


def test_firefox_draws_the_face_as_the_gl_renderer_does(firefox: Firefox) -> None:
    from PIL import Image

    offline, values = offline_image("assistant-headless", ["renderer.use=web", "audio.use=web"], {}, SIZE)
    assert firefox.js("mimika.missingUniforms") == []
    firefox.js(f"mimikaPose({values})")
    start = firefox.js("mimika.drawn")
    firefox.wait(lambda: firefox.js("mimika.drawn") >= start + 3, 30, "frames drawn")
    data = firefox.js("document.getElementById('face').toDataURL('image/png')")
    with Image.open(io.BytesIO(base64.b64decode(data.split(",", 1)[1]))) as image:
        page = np.asarray(image.convert("RGB"))
    firefox.js("mimikaPose(null)")
    found = compare(page, offline)
    assert found["mean"] <= 0.5 and found["far"] <= 0.002, found


def test_firefox_plays_speech_in_sync_with_captions_and_fades_on_interrupt(firefox: Firefox) -> None:
    firefox.js("(mimika.frames = [], mimika.words = [], mimikaSend({type: 'say', text: "
               "'Hello! [joy] Peter picked a peck of pickled peppers, and then he walked home.'}))")  # fmt: skip
    firefox.wait(lambda: firefox.js("mimika.audioRunning"), 30, "the AudioContext to run")
    firefox.wait(lambda: firefox.js("mimika.words.length") >= 13, 40, "every caption")
    end = firefox.js("mimika.words.at(-1).end")
    firefox.wait(lambda: firefox.js(f"mimika.frames.length > 0 && mimika.frames.at(-1).heard > {end}"), 40,
                 "the last word to be heard")  # fmt: skip
    frames = firefox.js("mimika.frames.filter((f) => f.audible)")
    assert len(frames) >= 10
    p95 = float(np.percentile(np.abs([f["drawn"] - f["heard"] for f in frames]), 95))
    assert p95 <= 0.020, f"drawn minus heard: p95 {p95 * 1000:.1f} ms"
    words = firefox.js("mimika.words")
    drawn = firefox.js("mimika.frames")
    late = [w for w in words if any(f["at"] < w["at"] and w["time"] <= f["heard"] < w["end"] for f in drawn)]
    assert not late, late

    firefox.js(
        "mimikaSend({type: 'say', text: 'A long sentence for the listener to interrupt before its end.'})"
    )
    firefox.wait(lambda: firefox.js("mimika.frames.length > 0 && mimika.frames.at(-1).audible"), 30, "speech")
    firefox.js("(mimika.fades = [], mimikaSend({type: 'interrupt'}))")
    fade = firefox.wait(
        lambda: firefox.js(
            "mimika.fades.length && mimika.fades[0].silentAt !== undefined && mimika.fades[0]"
        ),
        30,
        "the fade",
    )  # fmt: skip (10 s once ran out beside the whole suite)
    # The ramp ends 20 ms after the message reached the page, shortened by the time it took to
    # reach the audio thread (never below 5 ms): silent within 20 ms, measured by the first
    # render quantum played silent, unless the message took over 15 ms (under Xvfb on a loaded
    # 2-core machine, the full suite, Firefox's audio thread took 37 ms once)
    assert fade["startsAfter"] >= 0.0 and fade["silentAfter"] - fade["startsAfter"] >= 0.005 - 1e-4, fade
    assert fade["silentAt"] <= max(0.020, fade["startsAfter"] + 0.005) + 0.010, fade


def test_firefox_hears_every_utterance_in_sync_under_two_cpu_hogs(firefox: Firefox) -> None:
    """Beside two CPU hogs (on the page already warm: a fresh Firefox's first sound is the
    stall FIRST_SOUND_SECONDS describes, which hogs would only lengthen), every sentence is heard
    and the face keeps to the heard sample within 20 ms at p95."""
    with cpu_hogs(2, seconds=300):
        said, resyncs = hear_each(firefox, BUSY_SENTENCES), firefox.stats("resyncs")
    offsets = assert_every_utterance_heard(BUSY_SENTENCES, said)
    p50, p95 = np.percentile(offsets, [50, 95])
    print(
        f"drawn - heard p50 {p50 * 1000:.1f}, p95 {p95 * 1000:.1f} ms over {len(offsets)} frames; resyncs {resyncs}"
    )
    assert p95 <= 0.020, f"drawn minus heard: p95 {p95 * 1000:.1f} ms; resyncs {resyncs}"
