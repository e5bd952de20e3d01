"""The face in a web page, measured: the page's load, bytes on the wire, frame rate, viewers per server.

    python tools/bench_web.py                      # all three, about 4 minutes here
    python tools/bench_web.py --only wire --seconds 60
    python tools/bench_web.py --only fps --size 640
    python tools/bench_web.py --only viewers --viewers 1,25,50,100
    python tools/bench_web.py --only load          # first and later visits' bytes, first frame
    python tools/bench_web.py --only sync --hogs 2 # speech and face under two CPU hogs
    python tools/bench_web.py --only sync --hogs 2 --browser firefox
    python tools/bench_web.py --only look          # the Face and Hair pickers while it speaks

sync: headless Chromium (or, with `--browser firefox`, Firefox in a private Xvfb with a
private PulseAudio null sink, as tests/test_web_firefox.py runs it) speaks sentences with two
CPU hogs beside it and the server: the utterances heard, the face's drawn minus heard media
time over the audible frames, resyncs.

load: headless Chromium opens the page three times in one profile; the browser's resource
timing gives the bytes on the wire (gzipped, and 304s once its cache holds the files) and
the page the milliseconds from navigation to its first frame.

wire: a real `mimika serve --web` speaks `--seconds` of text while a program watches it
as a page does, its audio as PCM and then as Opus; every message is counted with its WebSocket header. The baseline, in the
same run: the same text rendered by the video renderer (H.264 + AAC, 640x640, 30 fps, the
default profile), its streams' bytes per second read from the file. Printed: bytes per
second of the face (weights), of the audio (16-bit PCM) and in all, and the ratios.

fps: headless Chromium (SwiftShader WebGL2, this machine's CPU) draws the page at
`--size` pixels while the face speaks; the median of the frames drawn per second over
several windows, per head, and what the page measures of a frame (mimika.poseMs, drawMs:
the weights and tessellation, and the draw calls; SwiftShader finishes a frame later).

viewers: N programs watch one face that speaks without a pause (a bounded load test on
loopback, `--window` seconds per N): the frames each got per second (the server sends 60),
the viewers dropped, and the server's CPU (its /proc utime + stime over the window).
The viewers run in one process on the same two cores (each walks the byte stream's frame
headers, no more), which takes CPU from the server.
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import contextlib
import itertools
import json
import os
import re
import statistics
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import websockets

ROOT = Path(__file__).resolve().parents[1]
TEXT = (
    "Hello! [joy] It is good to see you again. Let me tell you about the weather today. "
    "In the morning it was grey and cold, and the wind came in from the sea. "
    "[surprise] Then, quite suddenly, the sun broke through the clouds. "
    "[neutral] People came out of their houses and walked along the river. "
    "Children played in the park, and the dogs chased each other across the grass. "
    "By the afternoon the streets were warm, and the cafes were full of friends talking. "
    "[sadness 40%] In the evening the rain came back, and everybody hurried home. "
    "[joy 60%] But tomorrow, they say, will be a lovely day. "
)


def ws_header(payload: int) -> int:
    """Bytes of an unmasked server frame's header for a payload this long (RFC 6455)."""
    return 2 if payload <= 125 else 4 if payload <= 65535 else 10


class Server:
    """`mimika serve --web` in a subprocess, its stderr drained."""

    def __init__(self, *args: str) -> None:
        command = [sys.executable, "-m", "mimika.pipeline", "serve", "--port", "0", "--web", *args]
        self.process = subprocess.Popen(
            command, cwd=ROOT, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True
        )
        assert self.process.stderr is not None
        self.log: list[str] = []
        for line in self.process.stderr:
            self.log.append(line)
            found = re.search(r"listening on (ws://\S+)", line)
            if found:
                self.url = found.group(1)
                break
        else:
            raise SystemExit("server did not start:\n" + "".join(self.log))
        threading.Thread(target=lambda: self.log.extend(self.process.stderr or []), daemon=True).start()

    def cpu_seconds(self) -> float:
        fields = Path(f"/proc/{self.process.pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / 100.0  # utime, stime in clock ticks

    def stop(self) -> None:
        self.process.terminate()
        self.process.wait(timeout=30)


async def say_until(url: str, seconds: float) -> float:
    """Queue the text until `seconds` of speech are spoken; returns the media seconds spoken."""
    async with websockets.connect(url, max_size=2**22) as ws:
        await ws.recv()
        spoken = 0.0
        started: dict[int, float] = {}
        queued = 0
        while spoken < seconds:
            if queued < 2:
                await ws.send(json.dumps({"type": "say", "text": TEXT}))
                queued += 1
            event = json.loads(await ws.recv())
            if event["type"] == "started":
                started[event["id"]] = event["time"]
            elif event["type"] == "finished" and event["id"] in started:
                spoken += event["time"] - started[event["id"]]
                queued -= 1
        await ws.send(json.dumps({"type": "interrupt"}))
        return spoken


async def watcher(url: str, counts: dict[str, int], stop: asyncio.Event) -> None:
    origin = "http://" + url.split("//", 1)[1].rstrip("/")
    async with websockets.connect(url, additional_headers={"Origin": origin}, max_size=2**22) as ws:
        await ws.recv()
        await ws.send(json.dumps({"type": "watch"}))
        while not stop.is_set():
            try:
                message = await asyncio.wait_for(ws.recv(), 0.5)
            except TimeoutError:
                continue
            size = len(message) if isinstance(message, bytes) else len(message.encode())
            kind = "text" if isinstance(message, str) else "frames" if message[0] == 1 else "audio"
            counts[kind] = counts.get(kind, 0) + size + ws_header(size)
            counts[kind + "_messages"] = counts.get(kind + "_messages", 0) + 1


def wire(seconds: float, codec: str) -> None:
    server = Server("-p", "assistant-headless", "--set", f"audio.codec={codec}")
    try:
        counts: dict[str, int] = {}

        async def run() -> float:
            stop = asyncio.Event()
            task = asyncio.ensure_future(watcher(server.url, counts, stop))
            await asyncio.sleep(0.5)
            counts.clear()
            begin = time.monotonic()
            spoken = await say_until(server.url, seconds)
            counts["wall"] = int((time.monotonic() - begin) * 1000)
            stop.set()
            await task
            return spoken

        spoken = asyncio.run(run())
    finally:
        server.stop()
    wall = counts["wall"] / 1000
    face, audio, text = (
        counts.get("frames", 0) / wall,
        counts.get("audio", 0) / wall,
        counts.get("text", 0) / wall,
    )
    with tempfile.TemporaryDirectory() as folder:
        text_file = Path(folder) / "speech.txt"
        text_file.write_text(TEXT * max(1, round(seconds / 30)))
        out = Path(folder) / "speech.mp4"
        subprocess.run(
            [sys.executable, "-m", "mimika.pipeline", "render", "--text-file", str(text_file), "-o", str(out),
             "--set", "renderer.size=[640,640]"],
            cwd=ROOT, check=True, capture_output=True,
        )  # fmt: skip
        video, sound, duration = stream_rates(out)
    print(
        f"wire: {spoken:.1f} s of speech over {wall:.1f} s; {counts.get('frames_messages', 0) / wall:.1f} face frames/s"
    )
    kind = "PCM 16-bit, 22.05 kHz" if codec == "pcm" else "Opus 24 kbit/s"
    print(f"  page: face {face / 1000:.1f} kB/s, audio ({kind}) {audio / 1000:.1f} kB/s, "
          f"events {text / 1000:.2f} kB/s, all {(face + audio + text) / 1000:.1f} kB/s")  # fmt: skip
    print(f"  H.264 640x640 30 fps ({duration:.1f} s): video {video / 1000:.1f} kB/s, AAC {sound / 1000:.1f} kB/s, "
          f"all {(video + sound) / 1000:.1f} kB/s")  # fmt: skip
    print(
        f"  ratios: face / H.264 video {face / video:.3f}; page all / MP4 all {(face + audio + text) / (video + sound):.2f}"
    )


def stream_rates(path: Path) -> tuple[float, float, float]:
    """Bytes per second of the file's video and audio streams (packet sizes over duration)."""
    import av

    sizes = {"video": 0, "audio": 0}
    with av.open(str(path)) as container:
        duration = float(container.duration or 0) / 1e6
        for packet in container.demux():
            if packet.size:
                sizes[packet.stream.type] = sizes.get(packet.stream.type, 0) + packet.size
    return sizes["video"] / duration, sizes["audio"] / duration, duration


def fps(size: int, windows: int) -> None:
    sys.path.insert(0, str(ROOT / "tests"))
    from web_browser import Browser, wait_drawn

    for model in ("profile", "classic"):
        extra = ["--set", "animator.model=classic"] if model == "classic" else []
        server = Server("-p", "assistant-headless", *extra)
        browser = Browser()
        try:
            browser.open(server.url.replace("ws://", "http://") + f"?size={size}&autoplay")
            wait_drawn(browser)
            browser.js("mimikaSend({type: 'say', text: arguments[0]})", TEXT)
            browser.wait(lambda page=browser: page.stats("audioRunning"), 30, "audio")
            rates = []
            for _ in range(windows):
                first, begin = browser.stats("drawn"), time.monotonic()
                time.sleep(2.0)
                rates.append((browser.stats("drawn") - first) / (time.monotonic() - begin))
            renderer = browser.js(
                "const g = document.createElement('canvas').getContext('webgl2');"
                "const d = g.getExtension('WEBGL_debug_renderer_info');"
                "return d ? g.getParameter(d.UNMASKED_RENDERER_WEBGL) : g.getParameter(g.RENDERER)"
            )
            name = browser.js("return window.mimika.slots.length")
            pose, draw = browser.stats("poseMs"), browser.stats("drawMs")
        finally:
            browser.close()
            server.stop()
        print(f"fps: {model} head ({name} numbers a frame), {size}x{size}, {renderer}: "
              f"median {statistics.median(rates):.1f} frames/s (windows of 2 s: {', '.join(f'{r:.1f}' for r in rates)}); "
              f"in the page, pose {pose:.1f} ms and draw {draw:.1f} ms a frame")  # fmt: skip


LOOKS = [
    {"identity": "seed 2", "hair": "long"},
    {"identity": "seed 4", "hair": "none"},
    {"identity": "seed 2", "hair": "long"},
]
"""Looks the page switches to while it speaks: two new ones, then the first again (built then)."""


def look_switch(size: int) -> None:
    """The page switches look (mimika-face's setLook, as the pickers do) while the face speaks:
    seconds from the call to the new face (the server's build, unless it built that look
    before, the download and the page's set-up), and the longest gap between drawn frames
    meanwhile, beside the median gap (what a viewer sees stall)."""
    sys.path.insert(0, str(ROOT / "tests"))
    from web_browser import Browser, open_page

    server = Server("-p", "assistant-headless")
    browser = Browser()
    rows = []
    try:
        open_page(browser, server.url, size)
        for look in LOOKS:
            browser.js("mimikaSend({type: 'interrupt'}); mimikaSend({type: 'say', text: arguments[0]})", TEXT)
            browser.wait(lambda: browser.stats("audioRunning"), 30, "audio")
            time.sleep(1.0)
            browser.js(
                "window.lookDone = null; mimika.frames = []; const t0 = performance.now();"
                "mimikaFace.setLook(arguments[0]).then(() => { window.lookDone = performance.now() - t0; },"
                " (e) => { window.lookDone = -1; mimika.errors.push({message: String(e)}); })",
                look,
            )
            took = browser.wait(lambda: browser.value("window.lookDone"), 120, "the new look")
            time.sleep(0.5)
            at = [f["at"] for f in browser.stats("frames")]
            gaps = [b - a for a, b in itertools.pairwise(at)] or [float("nan")]
            rows.append((look, took / 1000, max(gaps), statistics.median(gaps), browser.stats("errors")))
    finally:
        browser.close()
        server.stop()
    for look, took, worst, median, errors in rows:
        print(f"look: {look['identity']}, hair {look['hair']}: the new face after {took:.2f} s; "
              f"longest gap between frames meanwhile {worst:.0f} ms (median {median:.0f} ms)"
              + (f"; errors {errors}" if errors else ""))  # fmt: skip


def first_load(visits: int) -> None:
    """The page's own resource timing: bytes on the wire (transferSize: headers and the
    gzipped bodies) at the first visit and at each visit after it in the same browser (its
    HTTP cache revalidates by ETag: 304s), and the milliseconds to the first frame drawn."""
    sys.path.insert(0, str(ROOT / "tests"))
    from web_browser import Browser, wait_drawn

    server = Server("-p", "assistant-headless")
    browser = Browser()
    try:
        url = server.url.replace("ws://", "http://") + "?size=320"
        for visit in range(1 + visits):
            browser.open(url)
            wait_drawn(browser, frames=1)
            entries = browser.js(
                "const nav = performance.getEntriesByType('navigation')[0];"
                "return [nav, ...performance.getEntriesByType('resource')].map(e => ["
                "e.name.split('/').pop().split('?')[0] || '/', e.transferSize, e.encodedBodySize, e.decodedBodySize])"
            )
            wire = sum(e[1] for e in entries)
            model = next((e for e in entries if e[0] == "model.bin"), None)
            first = browser.stats("firstFrameMs")
            label = "first visit" if visit == 0 else f"visit {visit + 1}"
            model_text = (
                f"model.bin {model[1]} B on the wire ({model[3]} B decoded)" if model else "no model fetch"
            )
            print(f"load: {label}: {wire} B on the wire over {len(entries)} files ({model_text}); "
                  f"first frame drawn at {first:.0f} ms after navigation")  # fmt: skip
    finally:
        browser.close()
        server.stop()


def sync_under_load(hogs: int, sentences: int, codec: str, browser_name: str) -> None:
    """The browser (headless Chromium, or Firefox in a private Xvfb and PulseAudio) plays
    `sentences` sentences with `hogs` CPU hogs beside the server and itself: utterances heard
    (frames drawn while each was audible), drawn minus heard media time over the audible
    frames (p50, p95, max), and the page's resyncs."""
    sys.path.insert(0, str(ROOT / "tests"))
    from cpu_hogs import cpu_hogs
    from web_browser import Browser, hear_each, open_page
    from web_firefox import firefox_with_sound

    texts = [t.strip() + "." for t in TEXT.split(".") if t.strip()][:sentences]
    with cpu_hogs(hogs):
        server = Server("-p", "assistant-headless", "--set", f"audio.codec={codec}")
        try:
            opened = firefox_with_sound() if browser_name == "firefox" else contextlib.closing(Browser())
            with opened as browser:
                open_page(browser, server.url, 320)
                said, resyncs = hear_each(browser, texts), browser.stats("resyncs") or []
                load = os.getloadavg()[0]
        finally:
            server.stop()
    heard = sum(len(one["audible"]) >= 3 for one in said)
    ms = sorted(abs(f["drawn"] - f["heard"]) * 1000 for one in said for f in one["audible"])
    p95 = ms[min(len(ms) - 1, int(0.95 * len(ms)))] if ms else float("nan")
    print(f"sync: {browser_name}, {hogs} CPU hogs, load {load:.1f}, {codec}: {heard}/{len(texts)} utterances heard; "
          f"drawn - heard over {len(ms)} audible frames: p50 {statistics.median(ms) if ms else float('nan'):.1f}, "
          f"p95 {p95:.1f}, max {max(ms, default=float('nan')):.1f} ms; {len(resyncs)} resyncs")  # fmt: skip


class RawViewer:
    """A viewer as cheap as a client can be: the handshake and `watch` by hand, then the
    byte stream walked frame header by frame header, counting face frames (so that one
    Python process can stand in for many pages without being the bottleneck)."""

    def __init__(self) -> None:
        self.frames = 0
        self.bytes = 0
        self.closed = False

    async def run(self, url: str, stop: asyncio.Event) -> None:
        host, port = url.split("//", 1)[1].rstrip("/").split(":")
        reader, writer = await asyncio.open_connection(host, int(port))
        key = base64.b64encode(os.urandom(16)).decode()
        writer.write(
            f"GET / HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
            f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n".encode()
        )
        await reader.readuntil(b"\r\n\r\n")
        payload = json.dumps({"type": "watch"}).encode()
        mask = os.urandom(4)
        writer.write(
            bytes([0x81, 0x80 | len(payload)]) + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
        )
        buffer = b""
        try:
            while not stop.is_set():
                try:
                    chunk = await asyncio.wait_for(reader.read(1 << 16), 0.5)
                except TimeoutError:
                    continue
                if not chunk:
                    self.closed = True
                    return
                self.bytes += len(chunk)
                buffer += chunk
                at = 0
                while len(buffer) - at >= 2:
                    size, head = buffer[at + 1] & 0x7F, 2
                    if size == 126:
                        if len(buffer) - at < 4:
                            break
                        size, head = struct.unpack_from(">H", buffer, at + 2)[0], 4
                    elif size == 127:
                        if len(buffer) - at < 10:
                            break
                        size, head = struct.unpack_from(">Q", buffer, at + 2)[0], 10
                    if len(buffer) - at < head + size:
                        break
                    if buffer[at] & 0x0F == 2 and size and buffer[at + head] == 1:
                        self.frames += 1
                    at += head + size
                buffer = buffer[at:]
        finally:
            writer.close()


def viewers(counts: list[int], window: float) -> None:
    server = Server("-p", "assistant-headless")
    try:

        async def speak(stop: asyncio.Event) -> None:
            async with websockets.connect(server.url) as ws:
                await ws.recv()
                while not stop.is_set():
                    await ws.send(json.dumps({"type": "say", "text": TEXT}))
                    while True:
                        event = json.loads(await ws.recv())
                        if event["type"] in ("queued", "error"):
                            break
                    await asyncio.sleep(5.0)

        async def step(n: int) -> None:
            stop = asyncio.Event()
            watchers = [RawViewer() for _ in range(n)]
            tasks = [asyncio.ensure_future(w.run(server.url, stop)) for w in watchers]
            await asyncio.sleep(2.0)  # all connected and watching
            for w in watchers:
                w.frames = w.bytes = 0
            cpu, begin = server.cpu_seconds(), time.monotonic()
            await asyncio.sleep(window)
            used, wall = server.cpu_seconds() - cpu, time.monotonic() - begin
            rates = sorted(w.frames / wall for w in watchers)
            kbs = statistics.median(w.bytes for w in watchers) / wall / 1000
            stop.set()
            await asyncio.gather(*tasks, return_exceptions=True)
            dropped = sum(w.closed for w in watchers)
            print(f"viewers: {n:4d}: frames/s per viewer min {rates[0]:.1f} median {statistics.median(rates):.1f}; "
                  f"dropped {dropped}; server CPU {100 * used / wall:.0f}% of a core; {kbs:.0f} kB/s each")  # fmt: skip

        async def run() -> None:
            stop = asyncio.Event()
            talker = asyncio.ensure_future(speak(stop))
            await asyncio.sleep(1.0)
            for n in counts:
                await step(n)
            stop.set()
            talker.cancel()

        asyncio.run(run())
    finally:
        server.stop()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=["wire", "fps", "viewers", "load", "sync", "look"], action="append")
    parser.add_argument("--hogs", type=int, default=2, help="CPU hogs beside the page, for the sync figure")
    parser.add_argument(
        "--browser",
        choices=["chromium", "firefox"],
        default="chromium",
        help="the page's browser, for the sync figure",
    )
    parser.add_argument("--sentences", type=int, default=6, help="sentences spoken, for the sync figure")
    parser.add_argument("--visits", type=int, default=2, help="visits after the first, for the load figure")
    parser.add_argument("--seconds", type=float, default=60.0, help="speech for the wire figure")
    parser.add_argument(
        "--codec", choices=["pcm", "opus"], action="append", help="the page's audio (both by default)"
    )
    parser.add_argument("--size", type=int, default=640, help="canvas side for the fps and look figures")
    parser.add_argument("--windows", type=int, default=5, help="2-second windows for the fps median")
    parser.add_argument("--viewers", default="1,50,100,200", help="viewer counts for the load test")
    parser.add_argument("--window", type=float, default=10.0, help="seconds per viewer count")
    args = parser.parse_args()
    chosen = args.only or ["load", "sync", "wire", "fps", "look", "viewers"]
    if "load" in chosen:
        first_load(args.visits)
    if "sync" in chosen:
        for codec in args.codec or ["pcm", "opus"]:
            sync_under_load(args.hogs, args.sentences, codec, args.browser)
    if "wire" in chosen:
        for codec in args.codec or ["pcm", "opus"]:
            wire(args.seconds, codec)
    if "fps" in chosen:
        fps(args.size, args.windows)
    if "look" in chosen:
        look_switch(args.size)
    if "viewers" in chosen:
        viewers([int(n) for n in args.viewers.split(",")], args.window)


if __name__ == "__main__":
    main()
