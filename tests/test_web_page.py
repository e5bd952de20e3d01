"""The page draws the face: headless Chromium's WebGL2 picture of a pose against the GL
renderer's offline picture of the same pose and camera (docs/web.md states the tolerance).

Real parts: `mimika serve --web` in a subprocess, Debian's Chromium (SwiftShader WebGL2),
the GL renderer offscreen over EGL. The page is fetched over HTTP from the server's port,
the model once; the pose is held on the page (mimikaPose) so both sides draw one moment.
"""

from __future__ import annotations

from pathlib import Path

import budgets
import pytest
from serve_process import ServeProcess
from web_browser import Browser, compare, need_chromium, offline_image, save_side_by_side, wait_drawn

pytestmark = budgets.BROWSER

SIZE = 640
MEAN_TOLERANCE = 0.5
"""Mean absolute difference per channel (0-255): measured 0.04 for both heads, posed."""
FAR_TOLERANCE = 0.002
"""Share of pixels off by more than 24 in some channel: measured 0.005% to 0.006% (edges
that SwiftShader and llvmpipe rasterize a pixel apart)."""
BLOCK_TOLERANCE = 8.0
"""Mean difference in the worst 16-pixel square: measured 1.0-5.6; with the eyes left
unturned by the gaze 15.5 (fitted head) and 83 (classic), under both tolerances above."""

POSES = {
    "neutral": {},
    "viseme": {"aa": 1.0, "joy": 0.6, "gaze_x": 0.2, "blink": 0.4, "head_yaw": 0.15},
}


@pytest.fixture(scope="module", params=["profile", "classic"])
def served(request):
    need_chromium()
    model = [] if request.param == "profile" else ["--set", "animator.model=classic"]
    server = ServeProcess("-p", "assistant-headless", "--web", *model)
    browser = Browser()
    try:
        yield request.param, model[1:], server, browser
    finally:
        browser.close()
        server.stop()


@pytest.mark.parametrize("pose", list(POSES))
def test_the_page_draws_the_face_as_the_gl_renderer_does(served, pose, tmp_path: Path) -> None:
    name, model, server, browser = served
    overrides = ["renderer.use=web", "audio.use=web", *model]
    offline, values = offline_image("assistant-headless", overrides, POSES[pose], SIZE)
    browser.open(server.url.replace("ws://", "http://") + f"?size={SIZE}")
    wait_drawn(browser)
    assert browser.stats("missingUniforms") == [], "plugins/gl's shaders have uniforms the page does not set"
    browser.js("mimikaPose(arguments[0])", values)
    wait_drawn(browser)
    page = browser.canvas()
    assert page.shape == offline.shape
    found = compare(page, offline)
    save_side_by_side(page, offline, str(tmp_path / f"{name}-{pose}.png"))
    assert found["mean"] <= MEAN_TOLERANCE and found["far"] <= FAR_TOLERANCE, (found, tmp_path)
    assert found["block"] <= BLOCK_TOLERANCE, (found, tmp_path)
    background = offline[5, 5].astype(int)
    assert (abs(page.astype(int) - background).max(axis=2) > 40).mean() > 0.1, "no face on the page"


def test_the_page_draws_the_face_in_another_look_as_the_gl_renderer_does(served, tmp_path: Path) -> None:
    """The Face and Hair pickers: the server builds the model in that look, the page swaps
    it in, and the same frame numbers pose it as the GL renderer poses that profile."""
    name, _, server, browser = served
    if name == "classic":
        browser.open(server.url.replace("ws://", "http://") + f"?size={SIZE}")
        browser.wait(
            lambda: browser.value("window.mimikaFace && mimikaFace.looks !== undefined"),
            what="the ready message",
        )
        assert browser.value("mimikaFace.looks") == {}, "the classic head offers no looks"
        return
    look = {"identity": "seed 3", "hair": "long"}
    overrides = ["renderer.use=web", "audio.use=web", "animator.identity={seed: 3}", "animator.hair=long"]
    offline, values = offline_image("assistant-headless", overrides, POSES["viseme"], SIZE)
    browser.open(server.url.replace("ws://", "http://") + f"?size={SIZE}")
    wait_drawn(browser)
    browser.wait(lambda: browser.value("mimikaFace.looks && mimikaFace.looks.hair"), what="the offered looks")
    assert "seed 3" in browser.value("mimikaFace.looks.identity")
    assert not browser.value("document.getElementById('hair-pick').hidden")
    browser.js(
        "window.oldFace = mimikaFace.face;"
        "mimikaFace.setLook(arguments[0]).catch((e) => mimika.errors.push({message: String(e)}))",
        look,
    )
    browser.wait(
        lambda: browser.stats("look") == look or browser.stats("errors"), 120, "the face in its new look"
    )
    assert browser.stats("errors") == []
    # another face, the same compiled programs (no shader compiled again for a look)
    assert browser.value(
        "mimikaFace.face !== oldFace && mimikaFace.face.programs.every((p, i) => p === oldFace.programs[i])"
    )
    browser.js("mimikaPose(arguments[0])", values)
    wait_drawn(browser)
    page = browser.canvas()
    found = compare(page, offline)
    save_side_by_side(page, offline, str(tmp_path / "look.png"))
    assert found["mean"] <= MEAN_TOLERANCE and found["far"] <= FAR_TOLERANCE, (found, tmp_path)
    # a look the server does not offer: one line naming it, and the face as it was
    browser.js("mimikaFace.setLook({hair: 'mohawk'}).catch((e) => { window.lookError = String(e); })")
    browser.wait(lambda: browser.value("window.lookError"), 30, "the refused look")
    assert "mohawk" in browser.value("window.lookError") and "offered: short, long, none" in browser.value(
        "window.lookError"
    )
    assert browser.stats("look") == look
