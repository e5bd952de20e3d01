"""The live driver's callbacks: registered by event name, run in order on one thread of their own.

A thread of their own so that a slow or failing callback never holds up synthesis or
the frame loop; in order so that a listener sees `utterance_started` before its words.
When each is raised is cues.py's business.
"""

from __future__ import annotations

import logging
import queue
import threading
from collections.abc import Callable
from typing import Any

log = logging.getLogger(__name__)

CALLBACKS = ("utterance_started", "utterance_finished", "word", "emotion", "error")

THREAD_NAME = "mimika-events"


class Callbacks:
    """Callbacks per name in CALLBACKS; emit() queues a call, the dispatcher thread makes it."""

    def __init__(self) -> None:
        self._callbacks: dict[str, list[Callable[..., Any]]] = {name: [] for name in CALLBACKS}
        self._queue: queue.Queue[tuple[str, tuple[Any, ...]] | None] = queue.Queue()
        self._thread: threading.Thread | None = None

    def on(self, name: str, callback: Callable[..., Any]) -> Callable[..., Any]:
        if name not in self._callbacks:
            raise ValueError(f"unknown live event '{name}' (known: {', '.join(CALLBACKS)})")
        self._callbacks[name].append(callback)
        return callback

    def emit(self, name: str, *args: Any) -> None:
        if self._callbacks[name]:
            self._queue.put((name, args))

    def start(self) -> None:
        self._thread = threading.Thread(target=self._dispatch, name=THREAD_NAME, daemon=True)
        self._thread.start()

    def close(self, timeout: float = 5.0) -> None:
        """Make the calls already queued, then end the thread (not waited for from a callback)."""
        self._queue.put(None)
        thread = self._thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=timeout)

    def _dispatch(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            name, args = item
            for callback in self._callbacks[name]:
                try:
                    callback(*args)
                except Exception:
                    log.exception("live %s callback failed", name)
