"""The microphone through PortAudio (sounddevice): macOS, Windows, bare ALSA. The callback's
ADC time gives each block's capture time."""

from __future__ import annotations

import contextlib
import queue
import time
from typing import Any

import numpy as np

from mimika.pipeline.api import StageError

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
                device=_input_device(sd, device), callback=self._callback,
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


def _inputs(sd: Any) -> dict[int, str]:
    try:
        return {i: str(d["name"]) for i, d in enumerate(sd.query_devices()) if d["max_input_channels"] > 0}
    except Exception:  # PortAudio not initialised, or no host API
        return {}


def _any_device(sd: Any) -> bool:
    try:
        return len(sd.query_devices()) > 0
    except Exception:
        return False


def _input_device(sd: Any, name: str | None) -> int | str | None:
    """The device to record from: `name` (an index or a name), else the default input, else
    the first input there is. PortAudio lists devices once, at import: when it saw no input
    then (a sound server started later) it is re-initialised once, as the sink does, but only
    when it saw no device at all: then no stream of this process can be open on it."""
    if name is not None:
        return int(name) if name.isdigit() else name
    inputs = _inputs(sd)
    if not inputs and not _any_device(sd):
        with contextlib.suppress(Exception):
            sd._terminate()
            sd._initialize()
        inputs = _inputs(sd)
    default = sd.default.device[0] if isinstance(sd.default.device, (list, tuple)) else -1
    with contextlib.suppress(TypeError, ValueError):
        if int(default) in inputs:
            return int(default)
    preferred = [i for i, n in inputs.items() if n in ("pulse", "default")]
    choices = preferred or list(inputs)
    return choices[0] if choices else None
