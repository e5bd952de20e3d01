"""The page's own microphone: getUserMedia in the page, 16 kHz over the WebSocket, the
server's listener (page_mic.py), the transcript back to the page and the face answering.
Chromium's fake capture device plays a WAV of espeak saying "Hello." into the page
(--use-file-for-fake-audio-capture); PocketSphinx, with the phrases the tests use, hears it.
A real server and headless Chromium."""

from __future__ import annotations

import budgets
import numpy as np
from serve_process import ServeProcess
from test_listen_wav import PHRASES
from virtual_mic import espeak_wav
from web_browser import Browser, need_chromium, wait_drawn

from mimika.pipeline.audio import read_wav, write_wav

pytestmark = budgets.MICROPHONE


def test_the_page_talks_to_the_face_through_its_own_microphone(tmp_path) -> None:
    need_chromium()
    # "Hello." after 8 s of silence: the fake device plays the file from when the page opens
    # it, and a loaded page takes a while more to start its worklet (after 4 s it missed the
    # word's start beside the whole suite, and PocketSphinx heard "goodbye")
    samples, rate = read_wav(espeak_wav(tmp_path / "said.wav", "Hello."))
    wav = tmp_path / "hello.wav"
    write_wav(wav, np.concatenate([np.zeros(8 * rate, np.float32), samples]), rate)
    phrases = "[" + ", ".join(PHRASES) + "]"
    server = ServeProcess(
        "-p", "assistant-headless", "--web",
        "--listen-set", "use=pocketsphinx", "--listen-set", f"phrases={phrases}",
    )  # fmt: skip
    flags = (
        "--use-fake-ui-for-media-stream",
        "--use-fake-device-for-media-stream",
        f"--use-file-for-fake-audio-capture={wav}%noloop",
    )
    browser = Browser(flags=flags)
    try:
        browser.open(server.url.replace("ws://", "http://") + "?size=160&autoplay")
        wait_drawn(browser)
        browser.wait(lambda: browser.stats("state") == "connected", 60, "the connection")
        assert browser.js("return !document.getElementById('talk').hidden"), "no Talk button"
        browser.js("document.getElementById('talk').click()")
        browser.wait(lambda: browser.stats("micBytes"), 30, "the microphone's audio to be sent")
        history = browser.wait(lambda: len(browser.stats("history")) >= 2 and browser.stats("history"), 90,
                               "the transcript and the face's answer")  # fmt: skip
        assert history[0] == {"who": "you", "text": "hello"}, history
        assert history[1]["who"] == "face" and "Hello" in history[1]["text"], history
        assert browser.js("return document.getElementById('talk').textContent") == "Stop talking"
        browser.js("document.getElementById('talk').click()")
        browser.wait(lambda: browser.js("return document.getElementById('talk').textContent") == "Talk", 30,
                     "the microphone to stop")  # fmt: skip
    finally:
        browser.close()
        code, log = server.stop()
    assert code == 0, log
