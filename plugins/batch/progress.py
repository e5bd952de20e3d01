"""A one-line bar over items on stderr: done, failed, rate and ETA."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class ItemProgress:
    """Redraws at most ten times a second on a terminal, and at every tenth of the work
    elsewhere (a CI log stays short)."""

    def __init__(self, total: int, stream: TextIO | None = None, width: int = 24) -> None:
        self.total = total
        self.stream = stream or sys.stderr
        self.width = width
        self.tty = self.stream.isatty()
        self.started = time.monotonic()
        self.done = self.failed = 0
        self._last_draw = 0.0
        self._last_decile = -1

    def update(self, status: str) -> None:
        if status == "done":
            self.done += 1
        else:
            self.failed += 1
        self.draw()

    @property
    def rate(self) -> float:
        """Items finished per minute so far."""
        elapsed = time.monotonic() - self.started
        return 60.0 * (self.done + self.failed) / elapsed if elapsed > 0 else 0.0

    def draw(self) -> None:
        finished = self.done + self.failed
        now = time.monotonic()
        final = finished >= self.total
        decile = finished * 10 // max(self.total, 1)
        if not final and self.tty and now - self._last_draw < 0.1:
            return
        if not final and not self.tty and decile == self._last_decile:
            return
        self._last_draw, self._last_decile = now, decile
        fraction = finished / max(self.total, 1)
        filled = round(self.width * fraction)
        rate = self.rate
        eta = (self.total - finished) / rate * 60 if rate > 0 else 0.0
        line = (
            f"batch [{'#' * filled}{'.' * (self.width - filled)}] {finished}/{self.total} "
            f"{self.done} done {self.failed} failed  {rate:.1f} clips/min  ETA {_clock(eta)}"
        )
        self.stream.write(("\r" if self.tty else "") + line + ("\n" if final or not self.tty else ""))
        self.stream.flush()


def _clock(seconds: float) -> str:
    seconds = round(seconds)
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"
