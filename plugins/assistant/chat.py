"""`mimika chat`: type a line, the face speaks the responder's reply, sentence by sentence.

Three threads: the reader takes lines from stdin, the turn worker asks the
responder and queues each sentence as soon as it is complete, and the calling
thread runs the live driver's render loop (a window wants the main thread). At a
terminal a new line interrupts the reply still being spoken (barge-in); piped
input (`program | mimika chat`) is spoken line after line, in full, and the command
ends when the last line has been heard.
"""

from __future__ import annotations

import queue
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import IO, Any

from mimika.pipeline.api import MimikaError, Utterance

from .assistant import Assistant
from .events import AssistantFailed, UtteranceStarted
from .listening import VoiceInput
from .responders import Responder, sentences_of

PROMPT = "you> "
CAPTION = "mimika> "


@dataclass
class _Turn:
    line: str
    cancelled: threading.Event = field(default_factory=threading.Event)


class Chat:
    def __init__(
        self,
        assistant: Assistant,
        responder: Responder,
        source: IO[str] = sys.stdin,
        out: Callable[[str], None] | None = None,
        interactive: bool | None = None,
        barge_in: bool = True,
        listener: Any = None,
    ) -> None:
        self.assistant = assistant
        self.responder = responder
        self.source = source
        self.interactive = source.isatty() if interactive is None else interactive
        self.barge_in = barge_in and self.interactive
        self._out = out or _print
        self._turns: queue.Queue[_Turn | None] = queue.Queue()
        self._current: _Turn | None = None
        self._handles: list[Utterance] = []
        self._lock = threading.Lock()
        self.finished = threading.Event()
        self.failed: str | None = None
        self.listener = listener
        """Voice in (`chat --listen`): what it hears are turns; input's end no longer ends the chat."""
        self.voice: VoiceInput | None = None

    def run(self) -> None:
        """Until end of input has been spoken, Ctrl-C, or the window closes."""
        self.assistant.add_listener(self._on_event)
        reader = threading.Thread(target=self._read, name="mimika-chat-read", daemon=True)
        worker = threading.Thread(target=self._work, name="mimika-chat-turns", daemon=True)
        worker.start()
        reader.start()
        if self.listener is not None:
            self.voice = VoiceInput(
                self.assistant, self.listener, self._heard, self._barge_in, self._on_heard
            )
            self.voice.start()
        try:
            self.assistant.run(until=self.finished.is_set)
        finally:
            self.finished.set()
            self._turns.put(None)
            if self.voice is not None:
                self.voice.close()
            self.responder.close()
            worker.join(timeout=3.0)
            if self.interactive:
                sys.stdout.write("\n")  # the shell's prompt on a line of its own
                sys.stdout.flush()

    # --- threads ---------------------------------------------------------------------

    def _read(self) -> None:
        if self.interactive:
            self._prompt()
        for raw in iter(self.source.readline, ""):
            line = raw.strip()
            if line:
                turn = _Turn(line)
                if self.barge_in:
                    self._barge_in()
                self._turns.put(turn)
            elif self.interactive:
                self._prompt()
            if self.finished.is_set():
                return
        if self.listener is None:
            self._turns.put(None)  # end of input: speak what is queued, then stop

    def _barge_in(self) -> None:
        with self._lock:
            current, handles = self._current, list(self._handles)
        while True:  # lines typed but not yet answered are dropped too
            try:
                waiting = self._turns.get_nowait()
            except queue.Empty:
                break
            if waiting is None:
                self._turns.put(None)
                break
        if current is not None:
            current.cancelled.set()
        if any(not h.done() for h in handles):
            self.assistant.interrupt()

    def _work(self) -> None:
        while not self.finished.is_set():
            turn = self._turns.get()
            if turn is None:
                break
            with self._lock:
                self._current = turn
            self._answer(turn)
        for handle in list(self._handles):  # let the last reply be heard to the end
            while not handle.done() and not self.finished.is_set():
                self.finished.wait(0.05)  # not handle.wait(): it raises the driver's error here
        self.finished.set()

    def _answer(self, turn: _Turn) -> None:
        pieces = self.responder.respond(turn.line)
        try:
            for sentence in sentences_of(pieces):
                if turn.cancelled.is_set() or self.finished.is_set():
                    return
                try:
                    handle = self.assistant.say(sentence)
                except MimikaError as exc:
                    self._error(f"{exc} (in {sentence[:40]!r})")
                    continue
                with self._lock:
                    self._handles = [h for h in self._handles if not h.done()] + [handle]
        except MimikaError as exc:
            self._error(str(exc))
        except Exception as exc:  # a third-party responder's bug ends its turn, not the chat
            self._error(f"responder {type(self.responder).__name__} failed: {type(exc).__name__}: {exc}")
        finally:
            close = getattr(pieces, "close", None)
            if close is not None:
                close()

    # --- voice in (from the listener's thread) ----------------------------------------------

    def _heard(self, text: str) -> None:
        self._turns.put(_Turn(text))

    def _on_heard(self, event: Any) -> None:
        if event.kind == "partial" and self.interactive:
            sys.stdout.write("\r\x1b[K" + PROMPT + event.text + " ...")
            sys.stdout.flush()
        elif event.kind == "final" and event.text.strip():
            self._out(("\r\x1b[K" if self.interactive else "") + PROMPT + event.text.strip())
        elif event.kind == "ended":
            if event.error:
                self._error(event.error)
            self._turns.put(None)  # the input is over: speak what is queued, then stop

    # --- output ------------------------------------------------------------------------

    def _on_event(self, event: object) -> None:
        if isinstance(event, UtteranceStarted):
            if self.interactive:  # over the prompt, then the prompt again below
                self._out("\r\x1b[K" + CAPTION + event.text.strip())
                self._prompt()
            else:
                self._out(CAPTION + event.text.strip())
        elif isinstance(event, AssistantFailed):  # run() raises it, and the command prints it
            self.failed = event.message
            self.finished.set()

    def _error(self, message: str) -> None:
        sys.stderr.write(f"mimika: error: {message}\n")
        sys.stderr.flush()

    def _prompt(self) -> None:
        if not self.finished.is_set():
            sys.stdout.write(PROMPT)
            sys.stdout.flush()


def _print(line: str) -> None:
    sys.stdout.write(line + "\n")
    sys.stdout.flush()
