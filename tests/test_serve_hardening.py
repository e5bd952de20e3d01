"""`mimika serve` against a hostile client (issue 12): an interrupt storm keeps memory
bounded, web pages need an allowed Origin, an interrupt drops waiting chat turns, no
message gives a traceback, and an utterance is cut off at max_utterance_seconds.

Server tests run a real `mimika serve` subprocess (assistant-headless, real espeak-ng)
and a real `websockets` client on 127.0.0.1; driver tests use the small test stages."""

from __future__ import annotations

import asyncio
import json
import random
import time
from pathlib import Path

import pytest
import websockets
from conftest import run_mimika
from mimika_testplugin import OpenMapper, ToneSynthesizer, TriangleAnimator
from serve_process import ServeProcess
from test_assistant_serve import Client

from mimika.pipeline.errors import ConfigError
from mimika.pipeline.events import Phoneme
from mimika.pipeline.live import LiveConfig, LiveDriver
from mimika.pipeline.live.ease import MAX_LINKS, EaseTrack
from mimika.plugins.assistant.protocol import Limits, ProtocolError, parse_message
from mimika.plugins.core.null_renderer import NullRenderer
from mimika.plugins.core.sinks import NullSink
from mimika.plugins.visemes.mapper import VisemeMapper

ALLOWED = "http://localhost:3000"
"""The origin the profile of the module's server allows; the command line adds another."""
CAP = 2.0
"""max_utterance_seconds of the module's server (MIMIKA_MAX_UTTERANCE_SECONDS)."""


# --- the storm: bounded by construction, not by luck --------------------------------------


def _chain(track) -> list[EaseTrack]:
    links = []
    while isinstance(track, EaseTrack):
        links.append(track)
        track = track.old
    return links


def tone_driver(ease: float) -> LiveDriver:
    """A live driver on a tone and a null sink: interrupts without sound or pixels."""
    return LiveDriver(
        ToneSynthesizer(),
        OpenMapper(),
        TriangleAnimator(),
        NullRenderer(),
        NullSink(),
        LiveConfig(fps=100, ease=ease),
    )


def test_an_interrupt_storm_keeps_only_the_eases_still_running() -> None:
    """Each interrupt eased from the last ease, which held every earlier mapper's track:
    200 interrupts in 0.6 s made a chain of 200. Now a link goes once it has eased."""
    driver = tone_driver(ease=0.05)
    with driver:
        started = driver.sink.clock.now()
        for n in range(200):
            driver.say(f"word{n} and more")
            time.sleep(0.001)
            driver.interrupt()
            time.sleep(0.002)
        newest = driver._ease
        assert newest is not None and newest.t0 - started > 0.3, "the storm was shorter than six eases"
        links = _chain(newest)
    assert len(links) <= MAX_LINKS + 1, f"{len(links)} eases chained: every interrupt kept the old tracks"
    for link in links[1:]:  # each kept link still blends at the newest interrupt
        assert link.t0 + link.ease > newest.t0


def test_a_burst_of_interrupts_faster_than_the_ease_keeps_at_most_max_links() -> None:
    """A thousand interrupts inside one ease: each frame sampled them all, recursively
    (past Python's recursion limit); now the oldest are cut short and the pose stays sane."""
    driver = tone_driver(ease=60.0)
    with driver:
        for _ in range(1000):
            driver.interrupt()
        links = _chain(driver._ease)
        pose = driver._ease.sample(driver.sink.clock.now() + 1.0)
    assert len(links) <= MAX_LINKS + 1
    assert pose.shape == (2,) and 0.0 <= pose.min() <= pose.max() <= 1.0


def test_a_fresh_track_is_written_from_its_start_not_from_zero() -> None:
    """The mapper an interrupt makes at media time 1000 s wrote idle life (10 Hz head and
    breath keys, blinks, gaze) and viseme weights from 0, on every interrupt."""
    mapper = VisemeMapper()
    mapper.track.forget_before(1000.0)  # what the live driver tells a fresh track
    mapper.advance(1000.25)
    assert mapper.track.key_count() < 60, f"{mapper.track.key_count()} keys for 0.25 s of idle life"
    for k, symbol in enumerate("hɛloʊ"):
        mapper.feed(Phoneme(1000.3 + 0.08 * k, 1000.38 + 0.08 * k, symbol, "ipa"))
    mapper.finish(1000.8)
    mapper.advance(1001.5)
    first = min(curve.times[0] for curve in mapper.track._curves if curve.times)
    assert first >= 1000.0, f"a key at {first:.2f} s, before the track's start"
    assert mapper.track.key_count() < 400
    assert mapper.track.value("sil", 1000.5) < 0.5, "the fresh track did not speak"


def test_a_long_utterance_is_cut_off_at_the_limit(monkeypatch) -> None:
    monkeypatch.setenv("MIMIKA_MAX_UTTERANCE_SECONDS", "0.6")
    driver = LiveDriver(
        ToneSynthesizer(), OpenMapper(), TriangleAnimator(), None, NullSink(), LiveConfig(fps=50)
    )
    with driver:
        long, after = driver.say("one two three four five six seven eight"), driver.say("after")
        with pytest.raises(ConfigError, match=r"longer than 0.6 s \(max_utterance_seconds"):
            long.wait(10)
        assert after.wait(10) and after.state == "done"
    rate = ToneSynthesizer.sample_rate
    assert long.state == "failed" and long.end_sample - long.start_sample <= 0.6 * rate
    assert after.start_sample >= long.end_sample and after.start_sample - long.start_sample < 0.7 * rate


# --- the message parser: every malformed message is a ProtocolError -------------------------

MALFORMED = {
    '{"type": ["say"]}': "bad_type",
    '{"type": {"a": 1}}': "bad_type",
    '{"type": 7}': "bad_type",
    '{"type": "say", "text": "a\\u0000b"}': "bad_text",
    '{"type": "say", "text": "hi \\ud800"}': "bad_text",
    '{"type": "chat", "text": "a\\u0000b"}': "bad_text",
    '{"type": "emotion", "name": "joy", "intensity": ' + "9" * 400 + "}": "bad_field",
    '{"type": "emotion", "name": ["joy"]}': "bad_field",
    '{"type": "cancel", "id": "7"}': "bad_field",
    '{"type": "say", "text": "' + '<break time=\\"10s\\"/>' * 13 + ' hi"}': "bad_text",
}


@pytest.mark.parametrize("raw", MALFORMED)
def test_malformed_message_gets_its_code(raw: str) -> None:
    with pytest.raises(ProtocolError) as refused:
        parse_message(raw, Limits())
    assert refused.value.code == MALFORMED[raw] and "\n" not in refused.value.message


def _value(rng: random.Random, depth: int = 0):
    kinds = ["str", "int", "big", "float", "bool", "null", "list", "dict"][: 8 if depth < 3 else 6]
    kind = rng.choice(kinds)
    if kind == "str":
        return rng.choice(["say", "joy", "", "\u0000", "\ud800", "[joy", "<break time='9s'/>", "x" * 50])
    if kind == "int":
        return rng.randint(-3, 3)
    if kind == "big":
        return 10 ** rng.randint(20, 400)
    if kind == "float":
        return rng.choice([0.5, -1e308, 1e308, 1e-300])
    if kind == "bool":
        return rng.random() < 0.5
    if kind == "null":
        return None
    if kind == "list":
        return [_value(rng, depth + 1) for _ in range(rng.randint(0, 3))]
    return {rng.choice(["type", "text", "id", "x"]): _value(rng, depth + 1) for _ in range(rng.randint(0, 3))}


def test_random_fields_never_escape_as_anything_but_a_protocol_error() -> None:
    rng = random.Random(12)
    fields = ["type", "text", "id", "name", "intensity", "ref", "extra"]
    types = ["say", "interrupt", "cancel", "emotion", "ping", "chat"]
    for _ in range(3000):
        message = {"type": rng.choice([*types, _value(rng)])}
        for name in rng.sample(fields, rng.randint(0, 3)):
            message[name] = _value(rng)
        try:
            parse_message(json.dumps(message), Limits())
        except ProtocolError as exc:
            assert "\n" not in exc.message and len(exc.message) < 400, exc.message
        except Exception as exc:  # the bug this test is for: a traceback in the server's log
            raise AssertionError(f"{message!r}: {type(exc).__name__}: {exc}") from None


# --- a real server -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    profile = tmp_path_factory.mktemp("serve") / "web.yaml"
    profile.write_text(f"extends: assistant-headless\nserve: {{allow_origin: [{ALLOWED}]}}\n")
    running = ServeProcess(
        "-p", str(profile), "--allow-origin", "https://Example.COM:443", "--responder", "rules",
        env={"MIMIKA_MAX_UTTERANCE_SECONDS": str(CAP)},
    )  # fmt: skip
    yield running
    code, log = running.stop()
    assert code == 0, log
    assert "Traceback" not in log and "mimika serve: stopped" in log


async def _handshake(url: str, origin: str | None) -> int:
    """The HTTP status of a handshake with this Origin header (None: no header)."""
    try:
        async with websockets.connect(url, origin=origin) as connection:
            await connection.recv()  # ready
            return 101
    except websockets.InvalidStatus as exc:
        return exc.response.status_code


def test_a_web_page_needs_an_allowed_origin(served) -> None:
    statuses = {
        origin: asyncio.run(_handshake(served.url, origin))
        for origin in (None, ALLOWED, "HTTP://LOCALHOST:3000", "https://example.com", "http://evil.example",
                       "http://localhost:3001", "null")
    }  # fmt: skip
    assert statuses == {
        None: 101,  # a program, not a browser page
        ALLOWED: 101,  # from the profile's serve.allow_origin
        "HTTP://LOCALHOST:3000": 101,
        "https://example.com": 101,  # --allow-origin, written with case and the default port
        "http://evil.example": 403,
        "http://localhost:3001": 403,
        "null": 403,  # a sandboxed page or a file
    }


def test_an_origin_that_is_not_one_is_a_one_line_error(tmp_path: Path) -> None:
    result = run_mimika("serve", "-p", "assistant-headless", "--allow-origin", "localhost:3000")
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        "mimika: error: --allow-origin: 'localhost:3000' is not an origin; write it as a browser sends it, "
        "scheme://host[:port], e.g. http://localhost:3000"
    ]
    profile = tmp_path / "bad.yaml"
    profile.write_text("extends: assistant-headless\nserve: {allow_origin: [http://a.example/page]}\n")
    result = run_mimika("serve", "-p", str(profile))
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        f"mimika: error: {profile}: serve.allow_origin: 'http://a.example/page' is not an origin; write it "
        "as a browser sends it, scheme://host[:port], e.g. http://localhost:3000"
    ]
    profile.write_text("extends: assistant-headless\nserve: {allow_origins: []}\n")
    result = run_mimika("serve", "-p", str(profile))
    assert result.returncode == 2 and "serve.allow_origins: unknown key" in result.stderr
    assert "Traceback" not in result.stderr


async def _chats_then_interrupt(url: str) -> Client:
    async with websockets.connect(url) as connection:
        client = Client(connection)
        await client.wait_for(lambda e: e["type"] == "ready")
        for n in range(5):
            await client.send({"type": "chat", "text": "Hello, Mimika!", "ref": n})
        await client.send({"type": "interrupt"})
        for n in range(5):
            await client.wait_for(lambda e, n=n: e["type"] == "replied" and e.get("ref") == n)
        queued = [e["id"] for e in client.events if e["type"] == "queued"]
        for ident in queued:
            await client.wait_for(lambda e, i=ident: e["type"] == "finished" and e["id"] == i)
        await client.send({"type": "ping", "ref": "after"})  # the server is still answering
        await client.wait_for(lambda e: e["type"] == "pong")
        return client


def test_interrupt_drops_the_chat_turns_still_waiting(served) -> None:
    client = asyncio.run(_chats_then_interrupt(served.url))
    replies = {e["ref"]: e for e in client.events if e["type"] == "replied"}
    for n in range(1, 5):  # sent before the interrupt, waiting behind turn 0: nothing of them
        assert replies[n]["ids"] == [] and replies[n]["interrupted"] is True, replies[n]
    finished = {e["id"]: e["state"] for e in client.events if e["type"] == "finished"}
    assert all(state == "cancelled" for state in finished.values()), finished  # turn 0's, if any
    assert "started" not in {e["type"] for e in client.events}


async def _exchange(url: str, raws: list[str]) -> list[dict]:
    async with websockets.connect(url) as connection:
        client = Client(connection)
        await client.wait_for(lambda e: e["type"] == "ready")
        for n, raw in enumerate(raws):  # one at a time: the ping's pong says it was answered
            await client.send(raw)
            await client.send({"type": "ping", "ref": f"mark{n}"})
            await client.wait_for(lambda e, n=n: e["type"] == "pong" and e.get("ref") == f"mark{n}")
        return [e for e in client.events if e["type"] == "error"]


def test_malformed_messages_get_clean_errors_and_no_traceback(served) -> None:
    errors = asyncio.run(_exchange(served.url, list(MALFORMED)))
    assert [e["code"] for e in errors] == list(MALFORMED.values())
    assert all("\n" not in e["message"] for e in errors)
    nul = errors[list(MALFORMED).index('{"type": "say", "text": "a\\u0000b"}')]
    assert "NUL" in nul["message"] and "column 2" in nul["message"]
    # the module fixture checks the server's log for a traceback when it stops


async def _long_utterance(url: str) -> Client:
    async with websockets.connect(url) as connection:
        client = Client(connection)
        await client.wait_for(lambda e: e["type"] == "ready")
        text = "This sentence is long enough to take far more than two seconds to say out loud, surely."
        await client.send({"type": "say", "text": text, "ref": "long"})
        queued = await client.wait_for(lambda e: e["type"] == "queued" and e.get("ref") == "long")
        await client.wait_for(lambda e: e["type"] == "finished" and e["id"] == queued["id"])
        await client.send({"type": "say", "text": "Next.", "ref": "next"})
        after = await client.wait_for(lambda e: e["type"] == "queued" and e.get("ref") == "next")
        await client.wait_for(lambda e: e["type"] == "finished" and e["id"] == after["id"])
        return client


def test_an_utterance_is_cut_off_at_max_utterance_seconds(served) -> None:
    client = asyncio.run(_long_utterance(served.url))
    started = [e for e in client.events if e["type"] == "started"]
    finished = [e for e in client.events if e["type"] == "finished"]
    assert [e["state"] for e in finished] == ["failed", "done"]
    assert "longer than 2 s (max_utterance_seconds" in finished[0]["error"]
    assert started[1]["time"] - started[0]["time"] <= CAP + 0.1, "the face was held past the limit"
