"""The page as a user meets it with plain `mimika serve --web`: a chat box that answers (the
demo rules by default) and keeps the conversation, an Intensity slider that works on its
own, and a load without console errors (the favicon). A real server and headless Chromium."""

from __future__ import annotations

import budgets
import pytest
from serve_process import ServeProcess
from web_browser import Browser, need_chromium, wait_drawn

pytestmark = budgets.BROWSER


@pytest.fixture(scope="module")
def page():
    need_chromium()
    server = ServeProcess("-p", "assistant-headless", "--web")
    browser = Browser()
    try:
        browser.open(server.url.replace("ws://", "http://") + "?size=240")
        wait_drawn(browser)
        browser.wait(lambda: browser.stats("state") == "connected", what="the connection")
        yield browser
    finally:
        browser.close()
        _, log = server.stop()
        assert "answered by the demo rules" in log, log


def chat(browser: Browser, text: str) -> None:
    browser.js(
        "document.getElementById('chat-text').value = arguments[0];"
        "document.getElementById('chat-form').requestSubmit();",
        text,
    )


def test_the_chat_box_answers_and_keeps_the_conversation(page: Browser) -> None:
    assert page.js("return !document.getElementById('chat-box').hidden"), "no chat box"
    chat(page, "Hello there!")
    history = page.wait(lambda: len(page.stats("history")) >= 2 and page.stats("history"), 60, "the reply")
    assert history[0] == {"who": "you", "text": "Hello there!"}
    assert history[1]["who"] == "face" and ("Hello" in history[1]["text"] or "Hi " in history[1]["text"])
    chat(page, "How are you?")
    history = page.wait(
        lambda: len(page.stats("history")) >= 4 and page.stats("history"), 60, "the second reply"
    )
    assert [h["who"] for h in history] == ["you", "face", "you", "face"]
    assert "very well" in history[3]["text"]
    shown = page.js(
        "return [...document.querySelectorAll('#history li')].map(li => li.className + ': ' + li.textContent)"
    )
    assert shown[0] == "you: Hello there!" and shown[2] == "you: How are you?" and len(shown) == 4, shown


def test_the_intensity_slider_alone_sets_the_emotions_strength(page: Browser) -> None:
    # a reply of the tests before, still being spoken on a busy machine, would set the Emotion
    # picker to its markers' emotions (as it should) and the slider would set that one: stop it
    page.js("mimikaSend({type: 'interrupt'})")
    page.wait(lambda: page.js("const f = mimika.frames.at(-1); return f && !f.audible"), 30, "silence")
    page.js(
        "const e = document.getElementById('emotion'); e.value = 'sadness';"
        "e.dispatchEvent(new Event('change'));"
    )
    page.wait(lambda: any(e["name"] == "sadness" for e in page.stats("emotions")), 30, "the emotion")
    page.js(
        "const s = document.getElementById('intensity'); s.value = '30';s.dispatchEvent(new Event('change'));"
    )
    page.wait(
        lambda: any(
            e["name"] == "sadness" and abs(e["intensity"] - 0.3) < 1e-6 for e in page.stats("emotions")
        ),
        30,
        "sadness at the slider's 30%",
    )


def test_the_page_loads_without_console_errors(page: Browser) -> None:
    errors = [entry["message"] for entry in page.driver.get_log("browser") if entry["level"] == "SEVERE"]
    assert not errors, errors


def test_the_voice_picker_offers_the_synthesizers_voices_and_switches(page: Browser) -> None:
    offered = page.js("return [...document.getElementById('voice').options].map(o => o.value)")
    assert "en-us" in offered and "en-gb" in offered and "uk" in offered, offered
    assert page.js("return document.getElementById('voice').value") == "en-us"
    page.js(
        "const v = document.getElementById('voice'); v.value = 'en-gb'; v.dispatchEvent(new Event('change'));"
    )
    page.wait(lambda: page.stats("voice") == "en-gb", 30, "the server to take the voice")
    page.js(
        "mimikaSend({type: 'interrupt'}); mimika.words = []; mimikaSend({type: 'say', text: 'Good evening.'})"
    )
    words = page.wait(
        lambda: [w["text"] for w in page.stats("words")][-2:] == ["Good", "evening"], 60, "its words"
    )
    assert words


def test_the_view_picker_turns_the_camera(page: Browser) -> None:
    def view(name: str):
        page.js(
            "const s = document.getElementById('view'); s.value = arguments[0]; s.dispatchEvent(new Event('change'));",
            name,
        )
        drawn = page.stats("drawn")
        page.wait(lambda: page.stats("drawn") > drawn + 3, 30, "frames in the new view")
        return page.canvas().astype(float)

    head, profile, bust, back = view("head"), view("profile"), view("bust"), view("head")
    assert abs(head - profile).mean() > 5.0, "the profile view looks like the front one"
    assert abs(head - back).mean() < abs(head - profile).mean() / 3, "the head view did not come back"
    assert abs(head - bust).mean() > 5.0, "the bust view (head and shoulders) looks like the head one"
