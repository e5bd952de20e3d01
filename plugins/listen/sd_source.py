"""The microphone through PortAudio (sounddevice): macOS, Windows, bare ALSA. The callback's
ADC time gives each block's capture time."""

from __future__ import annotations

import contextlib
import queue
import time
from typing import Any

import numpy as np

from pipeline.errors import StageError

from .blocks import FRAME, RATE, Block, Source


class SounddeviceSource(Source):
    name = "sounddevice"

    def __init__(self, device: str | None = None) -> None:
        try:
            import sounddevice as sd
        except OSError as exc:
            raise StageError(f"PortAudio is not available ({exc})") from None
        self._blocks: queue.Queue[Block | None] = queue.Queue(maxsize=500)
        try:
            self._stream = sd.InputStream(
                samplerate=RATE, channels=1, dtype="int16", blocksize=FRAME,
                device=_device(device), callback=self._callback,
            )  # fmt: skip
            self._stream.start()
        except Exception as exc:  # PortAudio's errors come as several types
            raise StageError(
                f"PortAudio: cannot record from {device or 'the default input'}: {exc}"
            ) from None
        self.device = device or "default"

    def _callback(self, data: np.ndarray, frames: int, when: Any, status: Any) -> None:
        age = max(0.0, float(when.currentTime - when.inputBufferAdcTime)) if when.currentTime else 0.0
        block = Block(data[:, 0].copy(), time.monotonic() - age)
        with contextlib.suppress(queue.Full):  # the reader is stuck: drop rather than grow
            self._blocks.put_nowait(block)

    def read(self) -> Block | None:
        while True:
            try:
                return self._blocks.get(timeout=0.5)
            except queue.Empty:
                stream = self._stream
                if stream is None or not stream.active:
                    return None

    def close(self) -> None:
        stream, self._stream = self._stream, None
        if stream is not None:
            stream.abort()
            stream.close()
            self._blocks.put(None)


def _device(name: str | None) -> int | str | None:
    return int(name) if name is not None and name.isdigit() else name
