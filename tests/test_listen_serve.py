"""`mimika serve` with a microphone: a client sends `listen`, and every client sees the
server hear (`speech`, `partial`, `transcript`) and answer (`queued`, `replied`, `started`).
The microphone here is a WAV file (source wav), so no sound server is needed."""

from __future__ import annotations

import json

import budgets
import pytest
from serve_process import ServeProcess
from test_listen_wav import PHRASES
from virtual_mic import espeak_wav
from websockets.sync.client import connect

pytestmark = budgets.MICROPHONE

WAIT = 60.0


def receive_until(ws, wanted: str, seen: list[dict]) -> dict:
    while True:
        message = json.loads(ws.recv(timeout=WAIT))
        seen.append(message)
        if message["type"] == wanted:
            return message


def test_listen_message_hears_and_answers(tmp_path):
    wav = espeak_wav(tmp_path / "hello.wav", "Hello.")
    phrases = "[" + ", ".join(PHRASES) + "]"
    server = ServeProcess(
        "-p", "assistant-headless", "-r", "rules",
        "--listen-set", "use=pocketsphinx", "--listen-set", "source=wav", "--listen-set", f"path={wav}",
        "--listen-set", f"phrases={phrases}",
    )  # fmt: skip
    try:
        with connect(server.url) as ws, connect(server.url) as other:
            assert json.loads(ws.recv(timeout=WAIT))["type"] == "ready"
            assert json.loads(other.recv(timeout=WAIT))["type"] == "ready"
            ws.send(json.dumps({"type": "listen", "ref": 1}))
            seen: list[dict] = []
            assert receive_until(ws, "listening", seen)["on"] is True
            heard = receive_until(ws, "transcript", seen)
            assert heard["text"] == "hello" and heard["start"] < heard["end"]
            assert "speech" in [m["type"] for m in seen]
            queued = receive_until(ws, "queued", seen)
            assert queued["text"].startswith("[joy 60%] Hello!")
            receive_until(ws, "replied", seen)
            # the first utterance may start before the reply is complete (a busy machine)
            started = next((m for m in seen if m["type"] == "started"), None) or receive_until(
                ws, "started", seen
            )
            assert started["id"] == queued["id"]
            # the other client saw the same
            theirs: list[dict] = []
            assert receive_until(other, "transcript", theirs)["text"] == "hello"
            receive_until(other, "queued", theirs)
            # the file ended: listening is off again, and listen off is answered too
            assert receive_until(ws, "listening", seen)["on"] is False
            ws.send(json.dumps({"type": "listen", "on": False}))
            assert receive_until(ws, "listening", seen)["on"] is False
    finally:
        code, log = server.stop()
    assert code == 0, log


@pytest.mark.parametrize(
    "message, code",
    [({"type": "listen", "on": "yes"}, "bad_field"), ({"type": "listen", "x": 1}, "bad_field")],
)
def test_listen_message_is_checked(message, code):
    from mimika.plugins.assistant.protocol import Limits, ProtocolError, parse_message

    with pytest.raises(ProtocolError) as raised:
        parse_message(json.dumps(message), Limits())
    assert raised.value.code == code


def test_a_server_without_a_microphone_says_so():
    server = ServeProcess("-p", "assistant-headless")
    try:
        with connect(server.url) as ws:
            json.loads(ws.recv(timeout=WAIT))
            ws.send(json.dumps({"type": "listen", "ref": "a"}))
            reply = json.loads(ws.recv(timeout=WAIT))
            assert reply["type"] == "error" and reply["code"] == "no_listener" and reply["ref"] == "a"
    finally:
        server.stop()
