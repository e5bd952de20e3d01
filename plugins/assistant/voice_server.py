"""`mimika serve`'s voice in: a `listen` message turns the server's microphone on or off.

What the listener hears goes to every client (`speech`, `partial`, `transcript`,
`barge_in`, `listening`; docs/protocol.md). A transcript is a chat turn of the server's
responder, whose `queued` and `replied` go to every client too (no client asked for it);
a barge-in interrupts at once, from the listener's thread, and drops the turn being
answered as an `interrupt` message would.
"""

from __future__ import annotations

import contextlib
import logging
import time
from collections.abc import Callable
from typing import Any

import websockets

from .listening import VoiceInput, listen_message
from .page_mic import PageMicrophone
from .protocol import Chat, ProtocolError, encode

log = logging.getLogger(__name__)


class _Everyone:
    """Stands for a connection where a turn's answers go to all clients."""

    def __init__(self, server: Any) -> None:
        self.server = server

    async def send(self, text: str) -> None:
        websockets.broadcast(self.server._readers(), text)


class ServerVoice:
    def __init__(self, server: Any, make_listener: Callable[[], Any]) -> None:
        self.server, self.make_listener = server, make_listener
        self.voice: VoiceInput | None = None
        self.microphone: PageMicrophone | None = None
        """The page whose microphone is heard (listen with source "page"), else the server's."""
        self.everyone = _Everyone(server)

    @property
    def on(self) -> bool:
        return self.voice is not None and not self.voice.ended.is_set()

    def listen(self, on: bool, ref: Any = None, page: Any = None) -> None:
        """Start or stop listening (on the server's loop); everyone hears of it. `page`: the
        connection whose own microphone to hear (its binary frames), else the server's."""
        if on and not (self.on and self._heard_from(page)):
            if self.server.responder is None:
                hint = "start the server with --responder (echo, rules, openai ...)"
                raise ProtocolError("no_responder", f"listen: heard words need a responder; {hint}", ref)
            self.close()
            listener = self.make_listener()
            self.microphone = PageMicrophone(page) if page is not None else None
            self.voice = VoiceInput(
                self.server.assistant, listener, self._turn, self._barge_in, self._event, self.microphone
            )
            self.voice.start()
        elif not on:
            self.close()
        self._broadcast({"type": "listening", "on": self.on, "source": "page" if self.microphone else "server",
                         "mono": time.monotonic()})  # fmt: skip

    def _heard_from(self, page: Any) -> bool:
        return (self.microphone.connection if self.microphone is not None else None) is page

    def hears(self, connection: Any) -> bool:
        """Whether this connection's microphone is the one being heard."""
        return self.on and self.microphone is not None and self.microphone.connection is connection

    def page_audio(self, data: bytes) -> str | None:
        """A binary frame of the page's microphone; the reason it was refused, else None."""
        return self.microphone.push(data, time.monotonic()) if self.microphone is not None else None

    def close(self) -> None:
        voice, self.voice = self.voice, None
        if voice is not None:
            voice.close()
        self.microphone = None

    # --- from the listener's thread ----------------------------------------------------
    def _barge_in(self) -> None:
        self.server.assistant.interrupt()  # now: the fade starts before the loop looks
        self._soon(self._drop_turn)

    def _drop_turn(self) -> None:
        self.server.turns.interrupt()

    def _turn(self, text: str) -> None:
        self._soon(lambda: self._start_turn(text))

    def _start_turn(self, text: str) -> None:
        message = Chat(text[: self.server.options.limits.max_text_chars])
        self.server.turns.start(self.everyone, message)

    def _event(self, event: Any) -> None:
        message = listen_message(event)
        if message is not None:
            self._soon(lambda: self._broadcast(message))

    def _broadcast(self, message: dict[str, Any]) -> None:
        message["clock"] = self.server.assistant.now()
        websockets.broadcast(self.server._readers(), encode(message))

    def _soon(self, call: Callable[[], None]) -> None:
        loop = self.server.loop
        if loop is not None and not loop.is_closed():
            with contextlib.suppress(RuntimeError):  # the loop is closing
                loop.call_soon_threadsafe(call)
