"""A one-line progress bar on stderr with the real-time factor, for long renders."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class ProgressBar:
    """Redraws at most ten times a second on a terminal, and every 10% elsewhere (logs stay short)."""

    def __init__(
        self, fps: float, label: str = "render", stream: TextIO | None = None, width: int = 28
    ) -> None:
        self.fps = fps
        self.label = label
        self.stream = stream or sys.stderr
        self.width = width
        self.tty = self.stream.isatty()
        self._last_draw = 0.0
        self._last_decile = -1

    def __call__(self, done: int, total: int, elapsed: float) -> None:
        now = time.monotonic()
        decile = done * 10 // max(total, 1)
        final = done >= total
        if self.tty and not final and now - self._last_draw < 0.1:
            return
        if not self.tty and not final and decile == self._last_decile:
            return
        self._last_draw, self._last_decile = now, decile
        fraction = done / max(total, 1)
        filled = round(self.width * fraction)
        speed = (done / self.fps) / elapsed if elapsed > 0 else 0.0
        line = (
            f"{self.label} [{'#' * filled}{'.' * (self.width - filled)}] {fraction:4.0%} "
            f"frame {done}/{total}  {speed:.1f}x real time"
        )
        end = "\n" if final or not self.tty else ""
        self.stream.write(("\r" if self.tty else "") + line + end)
        self.stream.flush()
