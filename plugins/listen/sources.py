"""Where a listener's audio comes from: 16 kHz mono 16-bit blocks, each with the capture
time (monotonic) of its first sample.

`wav` reads a file (any rate, resampled by FFmpeg through PyAV), paced at real time
unless `realtime: false`; the microphone comes through the same audio stacks as the
sinks: `pulse` (a native PulseAudio record stream, plugins/listen/pulse_source.py) and
`sounddevice` (PortAudio); `auto` tries them in that order.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np

from mimika.pipeline.api import ConfigError, StageError, read_wav

from .blocks import FRAME, RATE, Block, Source

log = logging.getLogger(__name__)


class WavSource(Source):
    """A WAV file as if spoken into a microphone: in 10 ms blocks, at real time's pace
    (or as fast as it is read), followed by `tail` seconds of silence so that the
    endpointer sees the speech end."""

    name = "wav"

    def __init__(self, path: Path, realtime: bool = True, tail: float = 1.0, gain: float = 1.0) -> None:
        samples, rate = read_wav(path)
        if rate != RATE:
            samples = _resample(samples, rate)
        silence = np.zeros(int(tail * RATE), np.float32)
        mixed = np.concatenate([samples.astype(np.float32) * gain, silence])
        self.samples = np.clip(np.round(mixed * 32767), -32768, 32767).astype(np.int16)
        self.realtime = realtime
        self._at = 0
        self._origin: float | None = None
        self._closed = False

    def read(self) -> Block | None:
        if self._closed or self._at >= len(self.samples):
            return None
        if self._origin is None:
            self._origin = time.monotonic()
        start = self._at
        stop = min(len(self.samples), start + FRAME)
        captured = self._origin + start / RATE
        if self.realtime:  # a microphone hands a block over once its last sample is in
            delay = captured + (stop - start) / RATE - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        self._at = stop
        return Block(self.samples[start:stop], captured)

    def close(self) -> None:
        self._closed = True


def _resample(samples: np.ndarray, rate: int) -> np.ndarray:
    import av

    frame = av.AudioFrame.from_ndarray(samples.astype(np.float32).reshape(1, -1), format="flt", layout="mono")
    frame.sample_rate = rate
    resampler = av.AudioResampler(format="flt", layout="mono", rate=RATE)
    pieces = [p.to_ndarray().reshape(-1) for p in resampler.resample(frame)]
    pieces += [p.to_ndarray().reshape(-1) for p in resampler.resample(None)]
    return np.concatenate(pieces) if pieces else np.zeros(0, np.float32)


def open_source(
    kind: str, path: Path | None, device: str | None, server: str | None, realtime: bool, where: str
) -> Source:
    """The source a listener's section names; a device that cannot be opened is one line."""
    if kind == "wav":
        if path is None:
            raise ConfigError(f"{where}.path: source wav needs a WAV file")
        return WavSource(path, realtime)
    if kind == "pulse":
        from .pulse_source import PulseSource

        return PulseSource(device, server)
    if kind == "sounddevice":
        from .sd_source import SounddeviceSource

        return SounddeviceSource(device)
    errors = []
    for name in ("pulse", "sounddevice"):
        try:
            return open_source(name, path, device, server, realtime, where)
        except StageError as exc:
            errors.append(f"{name}: {exc}")
    raise StageError("no microphone: " + "; ".join(errors))
