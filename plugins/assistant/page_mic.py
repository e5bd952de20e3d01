"""The page's own microphone as a listener's source (`listen` with `source: "page"`).

The page (plugins/web/static/mimika-face.js) captures with getUserMedia, takes it to
16 kHz in its AudioWorklet and sends binary WebSocket frames: kind 4, three bytes of
padding, the page's playout delay as float32 (how far behind the server what it plays is
heard), then int16 mono samples. A listener reads them as it reads a microphone: 16 kHz
int16 blocks with capture times. A block's capture time is put on the server's side of
the delay (its arrival, less its length and the page's delay), so that the echo gate
holds it against what the server's sink sent when the page was playing it: the page's
own loudspeaker is the echo the gate must not take for the user.
"""

from __future__ import annotations

import contextlib
import queue
import struct
from typing import Any

import numpy as np

from mimika.pipeline.api import CAPTURE_RATE, CaptureBlock, CaptureSource

KIND = 4
HEADER = struct.Struct("<B3xf")
MAX_DELAY = 10.0
MAX_QUEUED = 3000
"""Blocks (of one message each, 20 ms) held for a recognizer that fell behind: 60 s."""


class PageMicrophone(CaptureSource):
    """A listener's source fed by one page's binary frames; the listener's thread reads.
    A block's `captured` is the server's monotonic time it was heard at the page, less
    the page's delay."""

    name = "page"

    def __init__(self, connection: Any) -> None:
        self.connection = connection
        self._blocks: queue.Queue[CaptureBlock | None] = queue.Queue(MAX_QUEUED)
        self._closed = False
        self.dropped = 0

    def push(self, data: bytes, arrived: float) -> str | None:
        """One frame from the page; the reason it was refused, else None."""
        if len(data) < HEADER.size + 2 or (len(data) - HEADER.size) % 2:
            return "page audio: a frame is a header and 16-bit samples"
        kind, delay = HEADER.unpack_from(data)
        if kind != KIND or not 0.0 <= delay <= MAX_DELAY:
            return f"page audio: kind {kind} with delay {delay:.3g} s is not a microphone frame"
        if self._closed:
            return None
        samples = np.frombuffer(data, "<i2", offset=HEADER.size).astype(np.int16)
        block = CaptureBlock(samples, arrived - len(samples) / CAPTURE_RATE - delay)
        try:
            self._blocks.put_nowait(block)
        except queue.Full:
            self.dropped += 1
        return None

    def read(self) -> CaptureBlock | None:
        block = self._blocks.get()
        return None if self._closed else block

    def close(self) -> None:
        self._closed = True
        with contextlib.suppress(queue.Full):  # the reader is behind: it sees _closed at its next block
            self._blocks.put_nowait(None)
