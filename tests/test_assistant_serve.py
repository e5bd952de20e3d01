"""`mimika serve` as users run it: a real subprocess (assistant-headless, real espeak-ng, the
live driver) and a real `websockets` client, on 127.0.0.1 only."""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import statistics
import sys
import time
from pathlib import Path

import pytest
import websockets
from conftest import run_mimika
from serve_process import ServeProcess

LATE_LIMIT = 0.030
"""A word event must reach the client within 30 ms of the audio clock reaching the word."""

STALL_LIMIT = 0.25
"""The most one word's delivery may take where this test's own process waited for a core (two
CPU hogs beside the suite: once 51 ms): a word held back by buffering takes far longer."""


@pytest.fixture(scope="module")
def server():
    running = ServeProcess("-p", "assistant-headless", "--responder", "rules")
    yield running
    code, log = running.stop()
    assert code == 0, log
    assert "Traceback" not in log and "mimika serve: stopped" in log


class Client:
    """Receives in the background and stamps each event with its arrival (monotonic)."""

    def __init__(self, connection) -> None:
        self.connection = connection
        self.events: list[dict] = []
        self._new = asyncio.Event()
        self._task = asyncio.create_task(self._receive())

    async def _receive(self) -> None:
        async for raw in self.connection:
            event = json.loads(raw)
            event["arrived"] = time.monotonic()
            self.events.append(event)
            self._new.set()

    async def send(self, message: dict | str) -> None:
        await self.connection.send(message if isinstance(message, str) else json.dumps(message))

    async def wait_for(self, test, timeout: float = 20.0) -> dict:
        deadline = time.monotonic() + timeout
        seen = 0
        while True:
            for event in self.events[seen:]:
                if test(event):
                    return event
            seen = len(self.events)
            self._new.clear()
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise AssertionError(f"timed out; events so far: {self.events}")
            with contextlib.suppress(asyncio.TimeoutError):
                await asyncio.wait_for(self._new.wait(), remaining)

    def of(self, ident: int, kind: str | None = None) -> list[dict]:
        return [e for e in self.events if e.get("id") == ident and (kind is None or e["type"] == kind)]


async def _session(url: str) -> dict:
    async with websockets.connect(url) as connection:
        client = Client(connection)
        ready = await client.wait_for(lambda e: e["type"] == "ready")
        assert ready["protocol"] == 1
        texts = [
            "[joy 60%] Hello! Nice to see you.",
            "This second sentence is long enough to be interrupted in the middle of its words.",
            "The third one was queued behind it.",
        ]
        for ref, text in enumerate(texts):
            await client.send({"type": "say", "text": text, "ref": ref})
        queued = [
            await client.wait_for(lambda e, r=r: e["type"] == "queued" and e.get("ref") == r)
            for r in range(3)
        ]
        ids = [q["id"] for q in queued]
        assert len(set(ids)) == 3

        await client.wait_for(lambda e: e["type"] == "word" and e["id"] == ids[1] and e["text"] == "long")
        await client.send({"type": "interrupt"})
        await client.wait_for(lambda e: e["type"] == "finished" and e["id"] == ids[2])

        await client.send("{not json")
        malformed = await client.wait_for(lambda e: e["type"] == "error")
        await client.send({"type": "say", "text": "x" * 40_000, "ref": "big"})
        oversized = await client.wait_for(lambda e: e["type"] == "error" and e["code"] == "too_large")
        await client.send({"type": "emotion", "name": "surprise", "intensity": 0.7})
        emotion = await client.wait_for(lambda e: e["type"] == "emotion" and e["id"] is None)

        # still serving: a fourth utterance is spoken to the end
        await client.send({"type": "say", "text": "Still here.", "ref": "after"})
        after = await client.wait_for(lambda e: e["type"] == "queued" and e.get("ref") == "after")
        await client.wait_for(lambda e: e["type"] == "finished" and e["id"] == after["id"])
        await client.send({"type": "ping", "ref": 9})
        await client.wait_for(lambda e: e["type"] == "pong" and e.get("ref") == 9)
        return {
            "client": client,
            "ids": [*ids, after["id"]],
            "malformed": malformed,
            "oversized": oversized,
            "emotion": emotion,
        }


def test_three_utterances_an_interrupt_and_bad_messages(server):
    result = asyncio.run(_session(server.url))
    client, ids = result["client"], result["ids"]
    first, second, third, fourth = ids

    # order: each utterance queued, started, its words, finished; one at a time
    for ident, state in ((first, "done"), (second, "cancelled"), (third, "cancelled"), (fourth, "done")):
        mine = client.of(ident)
        kinds = [e["type"] for e in mine]
        assert kinds[0] == "queued" and kinds[-1] == "finished", kinds
        assert client.of(ident, "finished")[0]["state"] == state
        if ident != third:
            assert kinds[1] == "started" and "word" in kinds
            words = client.of(ident, "word")
            times = [w["time"] for w in words]
            assert times == sorted(times)
            started = client.of(ident, "started")[0]
            assert started["time"] <= times[0] and words[-1]["arrived"] <= mine[-1]["arrived"]
    assert "started" not in [e["type"] for e in client.of(third)]  # dropped by the interrupt
    assert [w["text"] for w in client.of(first, "word")] == ["Hello", "Nice", "to", "see", "you"]
    assert [w["text"] for w in client.of(fourth, "word")] == ["Still", "here"]
    spoken_second = [w["text"] for w in client.of(second, "word")]
    assert spoken_second[:4] == ["This", "second", "sentence", "is"] and "words" not in spoken_second
    assert client.of(first, "finished")[0]["arrived"] <= client.of(second, "started")[0]["arrived"]
    # the marker's emotion came as an event, in the first utterance
    assert [(e["name"], e["intensity"]) for e in client.of(first, "emotion")] == [("joy", 0.6)]
    # the first word of an utterance starts where the utterance does, or just after
    hello = client.of(first, "word")[0]
    assert 0 <= hello["time"] - client.of(first, "started")[0]["time"] < 0.2
    assert (hello["char_start"], hello["char_end"]) == (10, 15)

    # timing: every word left the server within 30 ms of the audio clock reaching it, and
    # reached us within 30 ms of that (the median; each within STALL_LIMIT, as a client that
    # waits for a core sees it)
    words = [e for e in client.events if e["type"] == "word"]
    lateness = []
    for word in words:
        at_send = word["clock"] - word["time"]
        in_transit = word["arrived"] - word["mono"]
        assert at_send >= -0.002 and in_transit >= 0, word
        assert at_send <= LATE_LIMIT and at_send + in_transit <= STALL_LIMIT, word
        lateness.append(at_send + in_transit)
    assert statistics.median(lateness) <= LATE_LIMIT, lateness

    assert result["malformed"]["code"] == "not_json"
    assert "40,041 bytes; the limit is 16,384" in result["oversized"]["message"]
    assert result["emotion"]["name"] == "surprise" and result["emotion"]["intensity"] == 0.7


async def _second_client(url: str) -> list[dict]:
    async with websockets.connect(url) as connection:
        client = Client(connection)
        await client.wait_for(lambda e: e["type"] == "ready")
        for raw in ('{"type": "say"}', "[]", '{"type": "dance"}', '{"type": "emotion", "name": "glee"}'):
            await client.send(raw)
        await client.wait_for(lambda e: sum(x["type"] == "error" for x in client.events) == 4)
        # a frame over the hard limit closes only this connection (1009), not the server
        await client.send("y" * (2 * 1024 * 1024))
        with pytest.raises(websockets.ConnectionClosed) as info:
            for _ in range(50):
                await connection.send('{"type": "ping"}')
                await asyncio.sleep(0.05)
        assert info.value.rcvd is not None and info.value.rcvd.code == 1009
        return [e for e in client.events if e["type"] == "error"]


def test_malformed_messages_get_errors_and_a_huge_frame_closes_only_its_connection(server):
    errors = asyncio.run(_second_client(server.url))
    assert [e["code"] for e in errors] == ["bad_field", "not_object", "bad_type", "bad_field"]

    async def still_serving() -> str:
        async with websockets.connect(server.url) as connection:
            await connection.send('{"type": "ping", "ref": "alive"}')
            while True:
                event = json.loads(await asyncio.wait_for(connection.recv(), 10))
                if event["type"] == "pong":
                    return event["ref"]

    assert asyncio.run(still_serving()) == "alive"


async def _chat(url: str) -> Client:
    async with websockets.connect(url) as connection:
        client = Client(connection)
        await client.wait_for(lambda e: e["type"] == "ready")
        await client.send({"type": "chat", "text": "Hello, Mimika!", "ref": "turn"})
        replied = await client.wait_for(lambda e: e["type"] == "replied")
        last = replied["ids"][-1]
        await client.wait_for(lambda e: e["type"] == "finished" and e["id"] == last)
        await client.send({"type": "chat", "text": "   ", "ref": "empty"})
        await client.wait_for(lambda e: e["type"] == "error" and e.get("ref") == "empty")
        return client


def test_chat_message_answered_by_the_responder_sentence_by_sentence(server):
    client = asyncio.run(_chat(server.url))
    queued = [e for e in client.events if e["type"] == "queued" and e.get("ref") == "turn"]
    assert [q["text"] for q in queued] == [
        "[joy 60%] Hello!",
        "Nice to see you.",
        "What shall we talk about?",
    ]
    replied = next(e for e in client.events if e["type"] == "replied")
    assert replied["ids"] == [q["id"] for q in queued] and replied["interrupted"] is False
    for q in queued:
        assert [e["state"] for e in client.of(q["id"], "finished")] == ["done"]
    assert [w["text"] for w in client.of(queued[2]["id"], "word")] == ["What", "shall", "we", "talk", "about"]
    assert next(e for e in client.events if e.get("ref") == "empty")["code"] == "bad_field"


def test_token_and_queue_limit():
    failing = f"{sys.executable} -c 'import sys; sys.stderr.write(\"model missing\\n\"); sys.exit(3)'"
    running = ServeProcess(
        "-p", "assistant-headless", "--token", "s3cret-token", "--max-queue", "2", "--command", failing
    )
    try:

        async def scenario() -> list[dict]:
            with pytest.raises(websockets.InvalidStatus) as refused:
                async with websockets.connect(running.url):
                    pass
            assert refused.value.response.status_code == 401
            with pytest.raises(websockets.InvalidStatus):
                async with websockets.connect(running.url + "?token=wrong-token"):
                    pass
            async with websockets.connect(running.url + "?token=s3cret-token") as connection:
                client = Client(connection)
                await client.wait_for(lambda e: e["type"] == "ready")
                for ref in range(3):
                    await client.send({"type": "say", "text": f"Number {ref}.", "ref": ref})
                await client.wait_for(lambda e: e.get("ref") == 2)
                await client.send({"type": "interrupt"})
                await client.send({"type": "chat", "text": "hello", "ref": "chat"})
                await client.wait_for(lambda e: e.get("ref") == "chat")
                return client.events

        events = asyncio.run(scenario())
        by_ref = {e.get("ref"): e for e in events if e["type"] in ("queued", "error")}
        assert by_ref[0]["type"] == by_ref[1]["type"] == "queued"
        assert by_ref[2]["type"] == "error" and by_ref[2]["code"] == "queue_full"
        failed = by_ref["chat"]
        assert failed["code"] == "responder_failed" and failed["message"].endswith("status 3: model missing")
    finally:
        code, log = running.stop()
    assert code == 0, log


def test_non_loopback_binding_needs_a_token():
    result = run_mimika("serve", "-p", "assistant-headless", "--host", "0.0.0.0", env={"MIMIKA_TOKEN": ""})
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        "mimika: error: --host 0.0.0.0: binding to a non-loopback address needs --token (or MIMIKA_TOKEN), "
        "so that only clients who know it can drive the face"
    ]


def test_port_in_use_is_one_line(server):
    port = server.url.rsplit(":", 1)[1].strip("/")
    result = run_mimika("serve", "-p", "assistant-headless", "--port", port, cwd=Path(os.getcwd()))
    assert result.returncode == 2, result.stderr
    assert "cannot listen" in result.stderr and "Traceback" not in result.stderr


def test_chat_without_a_responder_is_an_error():
    from mimika.plugins.assistant.server import AssistantServer, ServerOptions

    server = AssistantServer(assistant=None, options=ServerOptions())  # a chat never reaches the face
    reply = server._answer('{"type": "chat", "text": "hi", "ref": 1}', connection=None)
    assert reply is not None and reply["code"] == "no_responder" and reply["ref"] == 1


def test_ready_offers_the_voices_and_voice_switches_them(server):
    from websockets.sync.client import connect

    with connect(server.url) as ws:
        ready = json.loads(ws.recv(timeout=30))
        assert ready["voice"] == "en-us" and "en-gb" in ready["voices"] and "uk" in ready["voices"]
        replies = []
        for message in (
            {"type": "voice", "name": "en-gb", "ref": 1},
            {"type": "voice", "name": "xx-none", "ref": 2},
            {"type": "voice", "name": "", "ref": 3},
            {"type": "voice", "name": "en-us", "ref": 4},
        ):
            ws.send(json.dumps(message))
            replies.append(json.loads(ws.recv(timeout=30)))
    assert replies[0] == {"type": "voice", "name": "en-gb", "ref": 1}
    assert (
        replies[1]["type"] == "error"
        and replies[1]["code"] == "failed"
        and "xx-none" in replies[1]["message"]
    )
    assert replies[2]["code"] == "bad_field"
    assert replies[3]["name"] == "en-us"
