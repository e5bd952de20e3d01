"""Chat turns of `mimika serve`: the responder answers a `chat` message, and each sentence
it completes is queued to be spoken as soon as it comes; one turn at a time, and an
interrupt drops the turn in progress and the turns still waiting."""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import websockets
from websockets.asyncio.server import ServerConnection

from mimika.pipeline.api import MimikaError

from .protocol import Chat, ProtocolError, encode, error_event, with_ref
from .responders import Responder, SentenceSplitter

log = logging.getLogger(__name__)


class ChatTurns:
    """The turns of one server's responder, answered on a thread of their own."""

    def __init__(self, assistant: Any, responder: Responder | None, max_queue: int) -> None:
        self.assistant, self.responder, self.max_queue = assistant, responder, max_queue
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="mimika-responder")
        self._turn_lock: asyncio.Lock | None = None
        self.turn = 0
        """Bumped by interrupt: a chat turn still being answered stops queuing sentences."""
        self._tasks: set[asyncio.Future] = set()

    def interrupt(self) -> None:
        """The turn in progress stops queuing sentences; the waiting ones are dropped."""
        self.turn += 1

    def close(self) -> None:
        for task in list(self._tasks):
            task.cancel()
        self._executor.shutdown(wait=False, cancel_futures=True)

    def start(self, connection: ServerConnection, message: Chat) -> None:
        """Answer `message` after the turns before it; ProtocolError where there is no responder."""
        if self.responder is None:
            hint = "start the server with --responder (echo, rules, command ...)"
            raise ProtocolError("no_responder", f"chat: this server has no responder; {hint}", message.ref)
        task = asyncio.ensure_future(self._turn_of(connection, message, self.turn))
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    async def _turn_of(self, connection: ServerConnection, message: Chat, turn: int) -> None:
        """One turn at a time; each sentence is queued as soon as the responder completes it.
        `turn` is the interrupt count when the message came: a turn still waiting when an
        interrupt comes is dropped with the rest (answered `replied`, interrupted, no ids)."""
        if self._turn_lock is None:
            self._turn_lock = asyncio.Lock()
        async with self._turn_lock:
            loop = asyncio.get_running_loop()
            ids: list[int] = []
            ref = message.ref
            if self.turn != turn:
                await _send(connection, with_ref({"type": "replied", "ids": ids, "interrupted": True}, ref))
                return
            assert self.responder is not None
            pieces = self.responder.respond(message.text)
            splitter = SentenceSplitter()
            try:
                piece: str | None = ""
                while piece is not None and self.turn == turn:
                    piece = await loop.run_in_executor(self._executor, next, pieces, None)
                    for sentence in splitter.flush() if piece is None else splitter.feed(piece):
                        if self.turn != turn:
                            break
                        await _send(connection, self._say_sentence(sentence, ref, ids))
                done = {"type": "replied", "ids": ids, "interrupted": self.turn != turn}
                await _send(connection, with_ref(done, ref))
            except ProtocolError as exc:
                await _send(connection, error_event(exc.code, exc.message, ref))
            except MimikaError as exc:
                await _send(connection, error_event("responder_failed", str(exc), ref))
            except Exception as exc:  # a responder's bug ends its turn, not the server
                log.exception("responder failed")
                await _send(connection, error_event("responder_failed", f"{type(exc).__name__}: {exc}", ref))
            finally:
                with contextlib.suppress(Exception):
                    await loop.run_in_executor(self._executor, _close, pieces)

    def _say_sentence(self, sentence: str, ref: Any, ids: list[int]) -> dict[str, Any]:
        if self.assistant.pending() >= self.max_queue:
            raise ProtocolError(
                "queue_full", "chat: the queue is full; the rest of the reply is dropped", ref
            )
        handle = self.assistant.say(sentence)
        ids.append(handle.id)
        now = self.assistant.now()
        return with_ref(
            {"type": "queued", "id": handle.id, "text": sentence, "clock": now, "mono": time.monotonic()}, ref
        )


async def _send(connection: ServerConnection, event: dict[str, Any]) -> None:
    with contextlib.suppress(websockets.ConnectionClosed):
        await connection.send(encode(event))


def _close(pieces: Any) -> None:
    close = getattr(pieces, "close", None)
    if close is not None:
        close()
