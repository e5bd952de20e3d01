"""The `openai` responder against a small chat-completions server that speaks the protocol
byte for byte: HTTP/1.1, chunked transfer, `text/event-stream`, `data: {json}` events and
`data: [DONE]`. This is a protocol test: there is no language model on these machines."""

from __future__ import annotations

import json
import logging
import socket
import threading
from collections.abc import Callable

import pytest

from mimika.pipeline.errors import ConfigError, StageError
from mimika.pipeline.plugins import load_registry
from mimika.plugins.assistant.llm_markup import MarkupCleaner
from mimika.plugins.assistant.responders import MAX_SENTENCE_CHARS, build_responder, sentences_of

KEY = "sk-test-9f8e7d6c5b4a39281706f5e4d3c2b1a0"
WAIT = 30.0


class SseServer:
    """One request per connection; `script(request, send)` writes the answer."""

    def __init__(self) -> None:
        self.listener = socket.create_server(("127.0.0.1", 0))
        self.port = self.listener.getsockname()[1]
        self.requests: list[tuple[str, dict[str, str], dict]] = []
        self.script: Callable[[socket.socket], None] = lambda conn: None
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}/v1"

    def _serve(self) -> None:
        while True:
            try:
                conn, _ = self.listener.accept()
            except OSError:
                return
            with conn:
                try:
                    self._read_request(conn)
                    self.script(conn)
                except OSError:
                    pass

    def _read_request(self, conn: socket.socket) -> None:
        data = b""
        while b"\r\n\r\n" not in data:
            data += conn.recv(65536)
        head, body = data.split(b"\r\n\r\n", 1)
        lines = head.decode().split("\r\n")
        headers = {k.lower(): v.strip() for k, _, v in (h.partition(":") for h in lines[1:])}
        while len(body) < int(headers.get("content-length", 0)):
            body += conn.recv(65536)
        self.requests.append((lines[0], headers, json.loads(body)))

    def close(self) -> None:
        self.listener.close()


def start_stream(conn: socket.socket) -> None:
    conn.sendall(
        b"HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-cache\r\n"
        b"Transfer-Encoding: chunked\r\nConnection: close\r\n\r\n"
    )


def chunk(conn: socket.socket, payload: bytes) -> None:
    conn.sendall(b"%x\r\n%s\r\n" % (len(payload), payload))


def event(text: str | None, finish: str | None = None) -> bytes:
    delta = {} if text is None else {"content": text}
    body = {
        "id": "chatcmpl-1",
        "object": "chat.completion.chunk",
        "created": 1700000000,
        "model": "tiny",
        "choices": [{"index": 0, "delta": delta, "finish_reason": finish}],
    }
    return b"data: " + json.dumps(body, separators=(",", ":")).encode() + b"\n\n"


def end_stream(conn: socket.socket) -> None:
    chunk(conn, b"data: [DONE]\n\n")
    conn.sendall(b"0\r\n\r\n")


def answer_status(status: bytes, body: dict, extra: bytes = b"") -> Callable[[socket.socket], None]:
    def script(conn: socket.socket) -> None:
        payload = json.dumps(body).encode()
        conn.sendall(
            b"HTTP/1.1 " + status + b"\r\nContent-Type: application/json\r\n" + extra
            + b"Content-Length: %d\r\nConnection: close\r\n\r\n" % len(payload) + payload
        )  # fmt: skip

    return script


@pytest.fixture
def server():
    srv = SseServer()
    yield srv
    srv.close()


@pytest.fixture
def responder(server, monkeypatch):
    monkeypatch.setenv("MIMIKA_TEST_LLM_KEY", KEY)
    made = build_responder(
        load_registry(),
        "openai",
        {"base_url": server.url, "model": "tiny", "api_key_env": "MIMIKA_TEST_LLM_KEY", "timeout": 2},
    )
    yield made
    made.close()


def test_streams_sentences_as_they_complete(server, responder):
    """The first sentence is handed on while the server still holds back the rest."""
    release = threading.Event()

    def script(conn: socket.socket) -> None:
        start_stream(conn)
        for piece in ("[joy 60", "%] Hello", " there", ". How", " are"):
            chunk(conn, event(piece))
        assert release.wait(WAIT), "the test never asked for the rest"
        chunk(conn, event(" you?"))
        chunk(conn, event(None, "stop"))
        end_stream(conn)

    server.script = script
    sentences = sentences_of(responder.respond("hi"))
    first = next(sentences)
    assert first == "[joy 60%] Hello there."
    release.set()
    assert list(sentences) == ["How are you?"]
    line, headers, body = server.requests[0]
    assert line == "POST /v1/chat/completions HTTP/1.1"
    assert headers["authorization"] == f"Bearer {KEY}"
    assert body["stream"] is True and body["model"] == "tiny"
    assert body["messages"][0]["role"] == "system" and "[joy 60%]" in body["messages"][0]["content"]
    assert body["messages"][-1] == {"role": "user", "content": "hi"}


def test_history_carries_the_last_exchange(server, responder):
    def script(conn: socket.socket) -> None:
        start_stream(conn)
        chunk(conn, event("Fine."))
        end_stream(conn)

    server.script = script
    assert "".join(responder.respond("first")) == "Fine."
    assert "".join(responder.respond("second")) == "Fine."
    messages = server.requests[1][2]["messages"]
    assert [m["role"] for m in messages] == ["system", "user", "assistant", "user"]
    assert messages[1]["content"] == "first" and messages[2]["content"] == "Fine."


def test_unknown_markup_is_stripped(server, responder):
    def script(conn: socket.socket) -> None:
        start_stream(conn)
        # a marker cut between events, Markdown, a stage direction, reasoning, HTML
        for piece in (
            "<think>the user",
            " greets me</think>**Hi!** [laughs] [sur",
            "prise 0.8]Oh, <b>wow</b>.",
            " # Done",
        ):
            chunk(conn, event(piece))
        end_stream(conn)

    server.script = script
    said = "".join(responder.respond("hello"))
    assert said == "Hi!  [surprise 80%]Oh, wow.  Done"
    from mimika.pipeline.text import parse_marked_text

    parse_marked_text(said)  # the synthesizer will take it


def test_cleaner_escapes_what_would_be_markup():
    cleaner = MarkupCleaner()
    out = cleaner.feed("a [ b \\ c") + cleaner.flush()
    assert out == "a \\[ b \\\\ c"


@pytest.mark.parametrize(
    "script, words",
    [
        (
            answer_status(b"401 Unauthorized", {"error": {"message": f"Incorrect API key provided: {KEY}"}}),
            "401",
        ),
        (
            answer_status(
                b"429 Too Many Requests", {"error": {"message": "slow down"}}, b"Retry-After: 7\r\n"
            ),
            "429",
        ),
        (answer_status(b"500 Internal Server Error", {"error": "boom"}), "500"),
    ],
    ids=["401", "429", "500"],
)
def test_http_errors_end_the_turn_in_one_line(server, responder, script, words, caplog):
    server.script = script
    with caplog.at_level(logging.DEBUG), pytest.raises(StageError) as raised:
        list(responder.respond("hi"))
    message = str(raised.value)
    assert words in message and "\n" not in message
    assert KEY not in message and KEY[8:24] not in message
    assert KEY not in caplog.text
    if words == "429":
        assert "retry after 7 s" in message
    # the responder is still usable
    server.script = lambda conn: (start_stream(conn), chunk(conn, event("Back.")), end_stream(conn))
    assert "".join(responder.respond("again")) == "Back."


def test_broken_stream(server, responder):
    def script(conn: socket.socket) -> None:
        start_stream(conn)
        chunk(conn, event("Half a sen"))
        conn.shutdown(socket.SHUT_RDWR)  # the server dies mid-answer

    server.script = script
    pieces = responder.respond("hi")
    assert next(pieces) == "Half a sen"
    with pytest.raises(StageError, match="broke off after 10 characters"):
        next(pieces)


def test_stream_without_done(server, responder):
    server.script = lambda conn: (
        start_stream(conn),
        chunk(conn, event("No end.")),
        conn.sendall(b"0\r\n\r\n"),
    )
    with pytest.raises(StageError, match=r"no \[DONE\]"):
        list(responder.respond("hi"))


def test_timeout(server, responder):
    gone = threading.Event()

    def script(conn: socket.socket) -> None:
        start_stream(conn)
        chunk(conn, event("Slow"))
        gone.wait(WAIT)  # and then nothing: the responder's 2 s timeout ends the turn

    server.script = script
    try:
        with pytest.raises(StageError, match=r"no answer within 2 s"):
            list(responder.respond("hi"))
    finally:
        gone.set()


def test_refused_connection(monkeypatch):
    probe = socket.create_server(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()  # nothing listens there now
    monkeypatch.setenv("MIMIKA_TEST_LLM_KEY", KEY)
    made = build_responder(
        load_registry(),
        "openai",
        {"base_url": f"http://127.0.0.1:{port}/v1", "model": "m", "api_key_env": "MIMIKA_TEST_LLM_KEY"},
    )
    with pytest.raises(StageError, match="connection refused") as raised:
        list(made.respond("hi"))
    assert KEY not in str(raised.value)


def test_a_key_in_the_profile_is_refused_without_echoing_it():
    registry = load_registry()
    with pytest.raises(ConfigError) as raised:
        build_responder(registry, "openai", {"model": "m", "api_key_env": KEY})
    assert KEY not in str(raised.value) and "name of an environment variable" in str(raised.value)
    with pytest.raises(ConfigError, match="api_key: unknown key") as raised:
        build_responder(registry, "openai", {"model": "m", "api_key": KEY})
    assert KEY not in str(raised.value)


def test_chat_survives_a_failed_turn(server, monkeypatch, capsys):
    """`mimika chat -r openai`: a 401 is one line on stderr, and the next turn is spoken."""
    import io

    from mimika.plugins.assistant import Assistant
    from mimika.plugins.assistant.chat import Chat

    monkeypatch.setenv("MIMIKA_TEST_LLM_KEY", KEY)
    replies = iter(
        [
            answer_status(b"401 Unauthorized", {"error": {"message": f"bad key {KEY}"}}),
            lambda conn: (start_stream(conn), chunk(conn, event("[joy] Fine, thanks.")), end_stream(conn)),
        ]
    )
    server.script = lambda conn: next(replies)(conn)
    options = {"base_url": server.url, "model": "tiny", "api_key_env": "MIMIKA_TEST_LLM_KEY"}
    responder = build_responder(load_registry(), "openai", options)
    lines: list[str] = []
    assistant = Assistant.from_profile("assistant-headless")
    chat = Chat(assistant, responder, source=io.StringIO("hello\nhow are you\n"), out=lines.append)
    chat.run()
    err = capsys.readouterr().err
    assert "mimika: error: responder openai" in err and "401" in err
    assert KEY not in err and KEY not in "".join(lines)
    assert lines == ["mimika> Fine, thanks."]


def test_a_reply_with_no_sentence_end_comes_out_in_capped_sentences(server, responder):
    """A run-on reply is spoken in pieces of at most MAX_SENTENCE_CHARS, cut after a clause,
    while the server still streams: before, nothing came out until the stream ended."""
    release = threading.Event()
    clause = "we count the sheep, "

    def script(conn: socket.socket) -> None:
        start_stream(conn)
        for _ in range(100):
            chunk(conn, event(clause))
        assert release.wait(WAIT), "the test never asked for the rest"
        end_stream(conn)

    server.script = script
    sentences = sentences_of(responder.respond("count"))
    first = next(sentences)  # while the server holds back [DONE]
    release.set()
    said = [first, *sentences]
    assert all(len(s) <= MAX_SENTENCE_CHARS for s in said) and len(said) >= 5
    assert all(s.endswith(",") for s in said[:-1])
    assert " ".join(said) == (clause * 100).strip()
    words = list(sentences_of(["word " * 500]))  # no clause end: cut at a space
    assert all(len(s) <= MAX_SENTENCE_CHARS for s in words) and " ".join(words) == ("word " * 500).strip()


@pytest.mark.parametrize("filler", [event("la "), b": keep-alive\n\n"], ids=["tokens", "comments"])
def test_a_stream_that_never_ends_is_ended_by_turn_timeout(server, monkeypatch, filler):
    """`timeout` bounds each wait; a server that keeps sending is ended by turn_timeout."""
    import time

    gone = threading.Event()

    def script(conn: socket.socket) -> None:
        start_stream(conn)
        while not gone.is_set():  # for ever, until the responder hangs up
            chunk(conn, filler)
            gone.wait(0.05)

    server.script = script
    monkeypatch.setenv("MIMIKA_TEST_LLM_KEY", KEY)
    options = {"base_url": server.url, "model": "tiny", "api_key_env": "MIMIKA_TEST_LLM_KEY",
               "timeout": 2, "turn_timeout": 1}  # fmt: skip
    made = build_responder(load_registry(), "openai", options)
    started = time.monotonic()
    try:
        with pytest.raises(StageError, match=r"ran past turn_timeout \(1 s\)"):
            list(made.respond("hi"))
    finally:
        gone.set()
        made.close()
    assert time.monotonic() - started < 10
