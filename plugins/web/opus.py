"""Opus for the page's audio: about a tenth of PCM's bytes, decoded by the browser (WebCodecs).

Each contiguous run of audio on the session timeline (an utterance) is one Opus stream:
resampled to 48 kHz and encoded in 20 ms packets by libopus (PyAV). A packet is sent with
the media time of its first decoded sample (its pts counts the encoder's 312-sample
lookahead, so decoded audio lands where the input was), and the first packet of a run says
so, so the page starts a fresh decoder. A run ends when the driver releases the sink (the
utterance is written) or a chunk does not follow on: the encoder is flushed then.
"""

from __future__ import annotations

import struct
import threading
from collections.abc import Callable
from fractions import Fraction

import av
import numpy as np

OPUS_KIND = 3
RATE = 48000


def opus_message(time: float, first: bool, packet: bytes) -> bytes:
    """Binary: kind 3, a byte 1 on a run's first packet, 2 pad bytes, uint32 rate (48000),
    float64 media time of the packet's first decoded sample, then the Opus packet."""
    return struct.pack("<BB2xId", OPUS_KIND, 1 if first else 0, RATE, time) + packet


class OpusStream:
    """Encodes the sink's chunks run by run and hands each packet's message to `publish`."""

    def __init__(self, publish: Callable[[bytes], None], bitrate: int = 24000) -> None:
        self.publish = publish
        self.bitrate = bitrate
        self._encoder: av.AudioCodecContext | None = None
        self._resampler: av.AudioResampler | None = None
        self._origin = 0.0
        self._start_sample = 0
        self._next = -1
        self._rate = 0
        self._first = True
        self.bytes_sent = 0
        self._lock = threading.Lock()
        """write() comes from the synthesis thread, drop() from whoever interrupts."""

    def write(self, start_sample: int, samples: np.ndarray, rate: int) -> None:
        with self._lock:
            if self._encoder is None or start_sample != self._next or rate != self._rate:
                self._flush()
                self._start(start_sample, rate)
            pcm = np.clip(np.asarray(samples, np.float32) * 32767.0, -32768, 32767).astype(np.int16)
            frame = av.AudioFrame.from_ndarray(pcm[None, :], format="s16", layout="mono")
            frame.sample_rate = rate
            frame.pts = start_sample - self._start_sample  # the run's own clock: packets carry it on
            frame.time_base = Fraction(1, rate)
            assert self._resampler is not None and self._encoder is not None
            for resampled in self._resampler.resample(frame):
                self._send(self._encoder.encode(resampled))
            self._next = start_sample + len(pcm)

    def flush(self) -> None:
        """End the run: what the resampler and encoder hold goes out."""
        with self._lock:
            self._flush()

    def drop(self) -> None:
        """An interrupt: the run ends here, its unsent tail with it."""
        with self._lock:
            self._encoder = self._resampler = None

    def _flush(self) -> None:
        if self._encoder is None or self._resampler is None:
            return
        for resampled in self._resampler.resample(None):
            self._send(self._encoder.encode(resampled))
        self._send(self._encoder.encode(None))
        self._encoder = self._resampler = None

    def _start(self, start_sample: int, rate: int) -> None:
        encoder = av.CodecContext.create("libopus", "w")
        assert isinstance(encoder, av.AudioCodecContext)
        encoder.sample_rate = RATE
        encoder.layout = "mono"
        encoder.format = "s16"
        encoder.bit_rate = self.bitrate
        encoder.open()
        self._encoder = encoder
        self._resampler = av.AudioResampler(format="s16", layout="mono", rate=RATE)
        self._origin = start_sample / rate
        self._start_sample = start_sample
        self._rate = rate
        self._first = True

    def _send(self, packets: list[av.Packet]) -> None:
        for packet in packets:
            if packet.pts is None or packet.time_base is None:
                raise RuntimeError("libopus gave a packet without a time")
            when = self._origin + float(packet.pts * packet.time_base)
            message = opus_message(when, self._first, bytes(packet))
            self._first = False
            self.bytes_sent += len(message)
            self.publish(message)
