"""The microphone through PulseAudio (or PipeWire's pulse server), natively: a record stream
of libpulse-simple through ctypes, 10 ms fragments, 16 kHz mono 16-bit (the server resamples).

The blocking simple API is enough here: one thread reads, nothing is rewritten. The capture
time of a block is the time read() returned, less the stream's latency (what waits in the
source and in the stream's buffer) and the block's own length.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import threading
import time

import numpy as np

from mimika.pipeline.api import StageError

from .blocks import FRAME, RATE, Block, Source

_S16LE = 3
_RECORD = 2
_NO_VALUE = 0xFFFFFFFF


class _Spec(ctypes.Structure):
    _fields_ = [("format", ctypes.c_int), ("rate", ctypes.c_uint32), ("channels", ctypes.c_uint8)]


class _Attr(ctypes.Structure):
    _fields_ = [(name, ctypes.c_uint32) for name in ("maxlength", "tlength", "prebuf", "minreq", "fragsize")]


def _load() -> ctypes.CDLL:
    name = ctypes.util.find_library("pulse-simple") or "libpulse-simple.so.0"
    try:
        lib = ctypes.CDLL(name)
    except OSError as exc:
        raise StageError(f"libpulse-simple is not installed ({exc})") from None
    lib.pa_simple_new.restype = ctypes.c_void_p
    lib.pa_simple_new.argtypes = [
        ctypes.c_char_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p,
        ctypes.POINTER(_Spec), ctypes.c_void_p, ctypes.POINTER(_Attr), ctypes.POINTER(ctypes.c_int),
    ]  # fmt: skip
    lib.pa_simple_read.restype = ctypes.c_int
    lib.pa_simple_read.argtypes = [
        ctypes.c_void_p,
        ctypes.c_void_p,
        ctypes.c_size_t,
        ctypes.POINTER(ctypes.c_int),
    ]
    lib.pa_simple_get_latency.restype = ctypes.c_uint64
    lib.pa_simple_get_latency.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_int)]
    lib.pa_simple_free.restype = None
    lib.pa_simple_free.argtypes = [ctypes.c_void_p]
    lib.pa_strerror.restype = ctypes.c_char_p  # libpulse-simple links libpulse: its symbols resolve here
    lib.pa_strerror.argtypes = [ctypes.c_int]
    return lib


class PulseSource(Source):
    name = "pulse"

    def __init__(self, device: str | None = None, server: str | None = None, fragment: float = 0.01) -> None:
        self.lib = _load()
        spec = _Spec(_S16LE, RATE, 1)
        frag = 2 * max(FRAME, round(fragment * RATE))
        attr = _Attr(_NO_VALUE, _NO_VALUE, _NO_VALUE, _NO_VALUE, frag)
        error = ctypes.c_int(0)
        self._handle = self.lib.pa_simple_new(
            server.encode() if server else None, b"mimika", _RECORD,
            device.encode() if device else None, b"mimika listener",
            ctypes.byref(spec), None, ctypes.byref(attr), ctypes.byref(error),
        )  # fmt: skip
        if not self._handle:
            what = f"source {device!r}" if device else "the default source"
            raise StageError(f"PulseAudio: cannot record from {what}: {self._reason(error.value)}")
        self._buffer = np.zeros(FRAME, np.int16)
        self._lock = threading.Lock()
        self._closed = False
        self.device = device or "default"

    def _reason(self, code: int) -> str:
        text = self.lib.pa_strerror(code)
        return text.decode(errors="replace") if text else f"error {code}"

    def read(self) -> Block | None:
        with self._lock:
            if self._closed or not self._handle:
                return None
            error = ctypes.c_int(0)
            if (
                self.lib.pa_simple_read(
                    self._handle, self._buffer.ctypes.data, 2 * FRAME, ctypes.byref(error)
                )
                < 0
            ):
                raise StageError(f"PulseAudio: recording stopped: {self._reason(error.value)}")
            returned = time.monotonic()
            latency = self.lib.pa_simple_get_latency(self._handle, ctypes.byref(error)) / 1e6
            if latency > 10.0:  # (uint64) -1: no timing information yet
                latency = 0.0
        return Block(self._buffer.copy(), returned - latency - FRAME / RATE)

    def close(self) -> None:
        self._closed = True
        with self._lock:  # after the read in progress (10 ms at most)
            handle, self._handle = self._handle, None
            if handle:
                self.lib.pa_simple_free(handle)
