"""Several viewers of one face: each gets the model once and the same frames and audio, and a
viewer that stops reading is dropped before the server buffers for it without bound.

Real `mimika serve --web`, real sockets; the page in a real Chromium beside programs that
watch the same face over the WebSocket.
"""

from __future__ import annotations

import asyncio
import json
import socket
import struct
import time
from urllib.parse import urlsplit

import budgets
import pytest
import websockets
from serve_process import ServeProcess
from web_browser import Browser, need_chromium, wait_drawn

pytestmark = budgets.BROWSER

SENTENCE = "Two viewers see one face, and both of them hear the same words."


async def watch(url: str, until_finished: bool, sock: socket.socket | None = None):
    """Watch the face; returns (audio messages, frame messages) from the first `started`
    to its `finished` when `until_finished`, else the open connection."""
    origin = f"http://127.0.0.1:{urlsplit(url).port}"
    ws = await websockets.connect(url, additional_headers={"Origin": origin}, open_timeout=20, sock=sock,
                                  max_size=2**22)  # fmt: skip
    ready = json.loads(await asyncio.wait_for(ws.recv(), 20))
    assert ready["type"] == "ready" and ready["web"] is True
    await ws.send(json.dumps({"type": "watch"}))
    if not until_finished:
        return ws
    audio: list[bytes] = []
    frames: list[bytes] = []
    speaking = False
    try:
        async with asyncio.timeout(60):
            async for message in ws:
                if isinstance(message, bytes):
                    if speaking:
                        (audio if message[0] == 2 else frames).append(message)
                    continue
                event = json.loads(message)
                if event["type"] == "started":
                    speaking = True
                elif event["type"] == "finished" and speaking:
                    return audio, frames
    finally:
        await ws.close()
    raise AssertionError("no utterance finished")


async def say(url: str, text: str) -> None:
    async with websockets.connect(url, open_timeout=20) as ws:
        await ws.recv()
        await ws.send(json.dumps({"type": "say", "text": text}))
        assert json.loads(await asyncio.wait_for(ws.recv(), 20))["type"] == "queued"


def test_every_viewer_gets_the_model_once_and_the_same_frames_and_audio() -> None:
    need_chromium()
    server = ServeProcess("-p", "assistant-headless", "--web")
    browser = Browser()
    try:
        browser.open(server.url.replace("ws://", "http://") + "?size=160&autoplay")
        wait_drawn(browser)
        browser.wait(lambda: browser.stats("state") == "connected", what="the connection")
        before = browser.stats("bytes")["audio"]

        async def run():
            first = asyncio.ensure_future(watch(server.url, True))
            second = asyncio.ensure_future(watch(server.url, True))
            await asyncio.sleep(1.0)  # both watching
            await say(server.url, SENTENCE)
            return await first, await second

        (audio_a, frames_a), (audio_b, frames_b) = asyncio.run(run())
        assert audio_a and audio_a == audio_b, "the viewers got different audio"
        spoken = sum(len(m) - 16 for m in audio_a) / 2 / struct.unpack_from("<I", audio_a[0], 4)[0]
        assert spoken > 2.0, f"{spoken:.2f} s of audio"
        common = set(frames_a) & set(frames_b)
        assert len(common) >= 0.9 * min(len(frames_a), len(frames_b)) and len(frames_a) > 60
        browser.wait(lambda: browser.stats("bytes")["audio"] - before >= sum(map(len, audio_a)), 30,
                     "the page's audio")  # fmt: skip
        fetched = browser.js(
            "return performance.getEntriesByType('resource').filter(e => e.name.includes('model.bin')).length"
        )
        assert fetched == 1
    finally:
        browser.close()
        server.stop()


def test_a_viewer_that_stops_reading_is_dropped_and_the_others_go_on() -> None:
    server = ServeProcess("-p", "assistant-headless", "--web", env={"MIMIKA_MAX_VIEWER_UNREAD": "65536"})
    try:
        port = urlsplit(server.url).port

        async def run():
            stalled_socket = socket.socket()
            stalled_socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
            stalled_socket.connect(("127.0.0.1", port))
            stalled = await watch(server.url, False, stalled_socket)
            stalled.transport.pause_reading()  # stops reading, as a frozen tab does
            reader = asyncio.ensure_future(watch(server.url, True))
            await asyncio.sleep(0.5)
            await say(server.url, "A long sentence, spoken while one viewer has stopped reading. " * 3)
            audio, frames = await reader
            stalled.transport.resume_reading()
            closed = False
            deadline = time.monotonic() + 30
            try:
                while time.monotonic() < deadline:
                    await asyncio.wait_for(stalled.recv(), 30)
            except (websockets.ConnectionClosed, TimeoutError):
                closed = True
            return audio, frames, closed

        audio, frames, closed = asyncio.run(run())
        assert audio and frames, "the viewer that reads got nothing"
        assert closed, "the stalled viewer was not dropped"
    finally:
        code, log = server.stop()
    assert "dropped a viewer that stopped reading" in log, log[-2000:]
    assert code == 0


@pytest.mark.parametrize("kind", ["frame", "audio"])
def test_binary_frames_are_laid_out_as_docs_web_md_says(kind: str) -> None:
    import numpy as np

    from mimika.plugins.web.frames import audio_message, decode_frame, frame_message

    if kind == "frame":
        values = np.zeros(11, np.float32)
        values[[0, 3, 10]] = [0.5, -1.0, 17.25]
        data = frame_message(1.25, 1.0, values)
        assert struct.unpack_from("<B3xIdd", data) == (1, 11, 1.25, 1.0) and len(data) == 24 + 2 + 3 * 2
        assert data[24:26] == bytes([0b00001001, 0b00000100])
        time, clock, back = decode_frame(data)
        assert (time, clock) == (1.25, 1.0) and np.array_equal(back, values)
    else:
        data = audio_message(22050, 22050, np.array([0.5, -1.0, 2.0], np.float32))
        assert struct.unpack_from("<B3xId", data) == (2, 22050, 22050.0)
        assert list(np.frombuffer(data[16:], "<i2")) == [16383, -32767, 32767]


def test_the_page_shows_its_connection_and_reconnects_to_a_restarted_server() -> None:
    need_chromium()
    server = ServeProcess("-p", "assistant-headless", "--web")
    port = str(urlsplit(server.url).port)
    browser = Browser()
    again = None
    try:
        browser.open(server.url.replace("ws://", "http://") + "?size=160")
        browser.wait(lambda: browser.stats("state") == "connected", what="the connection")
        assert "connected" in browser.js("return document.getElementById('state').textContent")
        server.stop()
        # the page retries after 0.25 s, 0.5 s, 1 s ... (saying "connecting" meanwhile), so look
        # for what it says while it waits, not at one moment after it noticed
        state_text = "return document.getElementById('state').textContent"
        browser.wait(
            lambda: "reconnecting" in browser.js(state_text), 30, "the page to say it is reconnecting"
        )
        again = ServeProcess("-p", "assistant-headless", "--web", "--port", port)
        browser.wait(lambda: browser.stats("state") == "connected", 60, "the page to reconnect")
        before = browser.stats("messages")
        browser.wait(lambda: browser.stats("messages") > before + 30, 30, "frames from the new server")
    finally:
        browser.close()
        server.stop()
        if again is not None:
            again.stop()


def test_opus_packets_carry_the_media_time_their_decoded_audio_belongs_at() -> None:
    """Encoded by libopus (PyAV) as the web sink does, decoded by libopus again: placed at
    the times the packets carry, the audio lands where it was on the timeline (within a
    millisecond), and a run that does not follow on starts a fresh stream."""
    import av
    import numpy as np

    from mimika.plugins.web.opus import RATE, OpusStream

    sent: list[bytes] = []
    stream = OpusStream(sent.append)
    rate, start = 22050, 22050
    t = np.arange(rate) / rate
    tone = (0.4 * np.sin(2 * np.pi * (200 + 600 * t) * t) * np.hanning(rate)).astype(np.float32)
    for k in range(0, rate, 2205):  # chunks as the synthesizer writes them
        stream.write(start + k, tone[k : k + 2205], rate)
    stream.flush()
    firsts = [m[1] for m in sent]
    assert firsts[0] == 1 and not any(firsts[1:])
    decoder = av.CodecContext.create("libopus", "r")
    decoder.sample_rate, decoder.layout = RATE, "mono"
    timeline = np.zeros(3 * RATE, np.float32)
    for message in sent:
        (when,) = struct.unpack_from("<d", message, 8)
        for frame in decoder.decode(av.Packet(message[16:])):
            samples = frame.to_ndarray().reshape(-1).astype(np.float32)
            at = round(when * RATE)
            timeline[at : at + len(samples)] += samples
    reference = np.zeros_like(timeline)
    upsampled = np.interp(np.arange(round(len(tone) * RATE / rate)) / RATE, t, tone)
    reference[RATE : RATE + len(upsampled)] = upsampled
    lags = range(-96, 97)
    scores = [float(np.dot(np.roll(timeline, -lag), reference)) for lag in lags]
    best = list(lags)[int(np.argmax(scores))]
    assert abs(best) <= RATE // 1000, f"decoded audio {best / RATE * 1000:.2f} ms off its time"
    stream.write(3 * rate, tone[:2205], rate)  # a new run: a fresh stream
    assert [m[1] for m in sent[len(firsts) :]][:1] == [1]
