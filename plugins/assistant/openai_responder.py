"""The `openai` responder: any OpenAI-compatible chat-completions endpoint, streamed.

Hosted services and local model servers (llama.cpp's server, vLLM, Ollama, LM Studio)
speak the same protocol: POST `{base_url}/chat/completions` with `"stream": true`, and
the answer comes back as server-sent events, one `data: {json}` per token group, ending
with `data: [DONE]`. The reply is yielded token by token (the assistant's sentence
splitter queues each sentence as soon as it is complete), cleaned of markup Mimika does
not speak (plugins/assistant/llm_markup.py).

The key is read from the environment variable the profile names (`api_key_env`), never
from the profile, and it never appears in an error: anything the server sends back is
scrubbed of it before it is shown. Every failure (refused connection, 401, 429, a
timeout, a stream that breaks off) ends the turn with one line (StageError); the
assistant goes on.
"""

from __future__ import annotations

import http.client
import json
import os
import re
import ssl
import time
from collections.abc import Iterator
from typing import Any
from urllib.parse import urlsplit

from pydantic import Field, field_validator

from mimika.pipeline.api import BuildContext, ConfigError, StageConfig, StageError

from .llm_markup import MarkupCleaner
from .responders import Responder

DEFAULT_SYSTEM = (
    "You are Mimika, a friendly talking head. Your replies are spoken aloud by a speech "
    "synthesizer, so answer in one to three short, plain sentences: no lists, no Markdown, "
    "no emoji, no stage directions. You may show a feeling by putting an emotion marker "
    "before the words it colours: [joy], [sadness], [anger], [fear], [disgust], [surprise] "
    "or [neutral], optionally with an intensity such as [joy 60%]. Use no other brackets."
)
_VARIABLE = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,127}")
MAX_EVENT_BYTES = 1 << 20
"""Longest server-sent event line accepted; a longer one is a broken stream."""


class OpenAIResponder(Responder["OpenAIResponder.Config"]):
    class Config(StageConfig):
        model: str = Field(min_length=1)
        """The model's name as the server knows it (e.g. gpt-4o-mini, or a local model's)."""
        base_url: str = "https://api.openai.com/v1"
        """The API root; a local server is often http://127.0.0.1:8080/v1."""
        api_key_env: str | None = "OPENAI_API_KEY"
        """Name of the environment variable holding the key (never the key itself); when
        it is unset no Authorization header is sent (local servers need none)."""
        system: str = DEFAULT_SYSTEM
        """The system prompt (the default asks for short spoken sentences and emotion markers)."""
        temperature: float = Field(0.7, ge=0.0, le=2.0)
        timeout: float = Field(30.0, gt=0)
        """Seconds to wait for the connection and for each next piece of the stream."""
        turn_timeout: float = Field(120.0, gt=0)
        """Seconds one whole turn may stream. `timeout` bounds each wait only, so a server
        that keeps sending (a model stuck in a loop, keep-alive comments) would otherwise hold
        the turn, and the turns queued behind it, for ever."""
        max_tokens: int | None = Field(None, gt=0)
        history: int = Field(8, ge=0)
        """Earlier exchanges (user line and reply) sent along, for context."""

        @field_validator("base_url")
        @classmethod
        def _http_url(cls, value: str) -> str:
            parts = urlsplit(value)
            if parts.scheme not in ("http", "https") or not parts.hostname:
                raise ValueError("must be an http:// or https:// URL, e.g. http://127.0.0.1:8080/v1")
            return value.rstrip("/")

    def __init__(
        self, config: OpenAIResponder.Config | None = None, context: BuildContext | None = None
    ) -> None:
        super().__init__(config, context)
        variable = self.config.api_key_env
        if variable is not None and not _VARIABLE.fullmatch(variable):
            # checked here, not by the model: a validation error would quote the value, a key
            raise ConfigError(
                "responder openai: api_key_env: must be the name of an environment variable "
                "(such as OPENAI_API_KEY), not the key itself"
            )
        self._history: list[dict[str, str]] = []
        self._connection: http.client.HTTPConnection | None = None

    # --- a turn -------------------------------------------------------------------------
    def respond(self, line: str) -> Iterator[str]:
        cfg = self.config
        key = os.environ.get(cfg.api_key_env, "") if cfg.api_key_env else ""
        messages = [
            {"role": "system", "content": cfg.system},
            *self._history,
            {"role": "user", "content": line},
        ]
        body: dict[str, Any] = {
            "model": cfg.model,
            "messages": messages,
            "stream": True,
            "temperature": cfg.temperature,
        }
        if cfg.max_tokens is not None:
            body["max_tokens"] = cfg.max_tokens
        cleaner = MarkupCleaner()
        said: list[str] = []
        try:
            for token in self._stream(body, key):
                said.append(token)
                cleaned = cleaner.feed(token)
                if cleaned:
                    yield cleaned
            rest = cleaner.flush()
            if rest:
                yield rest
        finally:
            self._disconnect()
        self._remember(line, "".join(said))

    def close(self) -> None:
        self._disconnect()

    def _remember(self, line: str, reply: str) -> None:
        keep = 2 * self.config.history
        self._history = [
            *self._history,
            {"role": "user", "content": line},
            {"role": "assistant", "content": reply},
        ]
        self._history = self._history[-keep:] if keep else []

    # --- HTTP and server-sent events ----------------------------------------------------------
    def _stream(self, body: dict[str, Any], key: str) -> Iterator[str]:
        cfg = self.config
        url = f"{cfg.base_url}/chat/completions"
        where = f"responder openai: {_shown_url(url)}"
        headers = {"Content-Type": "application/json", "Accept": "text/event-stream"}
        if key:
            headers["Authorization"] = f"Bearer {key}"
        received = 0
        deadline = time.monotonic() + cfg.turn_timeout
        try:
            connection = self._connect()
            connection.request("POST", urlsplit(url).path or "/", json.dumps(body).encode(), headers)
            response = connection.getresponse()
            if response.status != 200:
                raise StageError(f"{where}: {_status_message(response, key, cfg.api_key_env)}")
            for data in _events(response, deadline):
                if data == "[DONE]":
                    return
                token = _content(data, key)
                received += len(token)
                if token:
                    yield token
            raise StageError(f"{where}: the stream broke off after {received} characters (no [DONE])")
        except TimeoutError:
            raise StageError(f"{where}: no answer within {cfg.timeout:g} s (timeout)") from None
        except _PastDeadline:
            raise StageError(
                f"{where}: the reply ran past turn_timeout ({cfg.turn_timeout:g} s) after"
                f" {received} characters; the turn is ended"
            ) from None
        except ConnectionRefusedError:
            raise StageError(f"{where}: connection refused (is the server running?)") from None
        except (http.client.IncompleteRead, ConnectionError, http.client.HTTPException, ssl.SSLError) as exc:
            what = _scrub(f"{type(exc).__name__}: {exc}", key)[:160]
            raise StageError(f"{where}: the stream broke off after {received} characters ({what})") from None
        except OSError as exc:
            reason = _scrub(exc.strerror or str(exc), key)[:160]
            raise StageError(f"{where}: cannot connect ({reason})") from None

    def _connect(self) -> http.client.HTTPConnection:
        parts = urlsplit(self.config.base_url)
        kind = http.client.HTTPSConnection if parts.scheme == "https" else http.client.HTTPConnection
        self._connection = kind(parts.hostname or "", parts.port, timeout=self.config.timeout)
        return self._connection

    def _disconnect(self) -> None:
        connection, self._connection = self._connection, None
        if connection is not None:
            connection.close()


class _PastDeadline(Exception):
    """The stream went on past the turn's deadline (turn_timeout)."""


def _events(response: http.client.HTTPResponse, deadline: float) -> Iterator[str]:
    """The `data:` payloads of a server-sent event stream (multi-line data joined by \\n;
    comments, `event:` and `id:` lines ignored), until `deadline` (time.monotonic())."""
    data: list[str] = []
    while True:
        if time.monotonic() > deadline:  # checked per line: comments count as much as tokens
            raise _PastDeadline
        raw = response.readline(MAX_EVENT_BYTES + 1)
        if not raw:
            return
        if len(raw) > MAX_EVENT_BYTES:
            raise http.client.HTTPException(f"an event line is longer than {MAX_EVENT_BYTES} bytes")
        line = raw.decode("utf-8", errors="replace").rstrip("\r\n")
        if not line:
            if data:
                yield "\n".join(data)
                data = []
            continue
        if line.startswith(":"):
            continue
        field, _, value = line.partition(":")
        if field == "data":
            data.append(value[1:] if value.startswith(" ") else value)


def _content(data: str, key: str) -> str:
    """The text of one chunk (`choices[0].delta.content`); an `error` object ends the turn."""
    try:
        chunk = json.loads(data)
    except ValueError:
        raise http.client.HTTPException(f"an event is not JSON: {data[:60]!r}") from None
    if not isinstance(chunk, dict):
        raise http.client.HTTPException("an event is not a JSON object")
    if "error" in chunk:
        raise StageError(f"responder openai: the server reported an error: {_error_text(chunk, key)}")
    choices = chunk.get("choices") or []
    if not isinstance(choices, list) or not choices or not isinstance(choices[0], dict):
        return ""
    delta = choices[0].get("delta") or {}
    content = delta.get("content") if isinstance(delta, dict) else None
    return content if isinstance(content, str) else ""


def _status_message(response: http.client.HTTPResponse, key: str, variable: str | None) -> str:
    status = response.status
    try:
        detail = json.loads(response.read(65536) or b"{}")
    except ValueError:
        detail = {}
    said = _error_text(detail, key) if isinstance(detail, dict) else ""
    said = f": {said}" if said else ""
    name = f"{status} {response.reason}".strip()
    if status == 401:
        hint = f"check ${variable}" if variable else "set api_key_env to the variable holding the key"
        return f"the server refused the key ({name}; {hint}){said}"
    if status == 429:
        after = response.getheader("Retry-After")
        wait = f"; retry after {after} s" if after and after.isdigit() else ""
        return f"rate limited or out of quota ({name}{wait}){said}"
    if status == 404:
        return f"not found ({name}; is base_url the API root, e.g. .../v1, and the model known?){said}"
    return f"the server answered {name}{said}"


def _error_text(detail: dict[str, Any], key: str) -> str:
    error = detail.get("error")
    message = error.get("message") if isinstance(error, dict) else error
    return _scrub(str(message), key)[:200] if message else ""


def _scrub(text: str, key: str) -> str:
    """`text` with the key (and any long piece of it a server quotes back) masked."""
    if not key:
        return text
    text = text.replace(key, "***")
    for size in (len(key) // 2, 8):
        if size >= 8:
            for start in range(0, len(key) - size + 1):
                text = text.replace(key[start : start + size], "***")
    return text


def _shown_url(url: str) -> str:
    """The URL without any user:password or query (a key may hide in either)."""
    parts = urlsplit(url)
    host = parts.hostname or ""
    port = f":{parts.port}" if parts.port else ""
    return f"{parts.scheme}://{host}{port}{parts.path}"
