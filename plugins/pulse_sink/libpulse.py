"""A small ctypes binding of libpulse's asynchronous API: one playback stream, nothing more.

Why not PortAudio: PortAudio reaches PulseAudio (or PipeWire's pulse server) through
ALSA's pulse plugin, which can neither rewrite queued audio nor flush it without
reconnecting. The native API can (`pa_stream_write` with a seek), so the server may
hold a deep buffer against scheduling stalls while an interrupt still fades within
milliseconds. Everything runs on a `pa_threaded_mainloop`: callbacks come on its
thread, and every other call is made holding its lock (`Connection.locked`).
Tested against PulseAudio 16; PipeWire's pulse server speaks the same protocol,
seeks included, but is not tested here.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import threading
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

FLOAT32LE = 5
SEEK_ABSOLUTE = 1
STREAM_INTERPOLATE_TIMING = 0x0002
STREAM_AUTO_TIMING_UPDATE = 0x0008
STREAM_EARLY_REQUESTS = 0x4000
CONTEXT_NOAUTOSPAWN = 0x0001
_CONTEXT_READY, _CONTEXT_FAILED, _CONTEXT_TERMINATED = 4, 5, 6
_STREAM_READY, _STREAM_FAILED, _STREAM_TERMINATED = 2, 3, 4
_NO_VALUE = 0xFFFFFFFF  # (uint32_t) -1: "let the server choose"


class PulseError(RuntimeError):
    """libpulse is missing, the server cannot be reached, or the stream failed."""


class SampleSpec(ctypes.Structure):
    _fields_ = [("format", ctypes.c_int), ("rate", ctypes.c_uint32), ("channels", ctypes.c_uint8)]


class BufferAttr(ctypes.Structure):
    _fields_ = [(name, ctypes.c_uint32) for name in ("maxlength", "tlength", "prebuf", "minreq", "fragsize")]


_STATE_CB = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)
_REQUEST_CB = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p)
_NOTIFY_CB = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)

_SIGNATURES: dict[str, tuple[object, list[object]]] = {
    "pa_threaded_mainloop_new": (ctypes.c_void_p, []),
    "pa_threaded_mainloop_free": (None, [ctypes.c_void_p]),
    "pa_threaded_mainloop_start": (ctypes.c_int, [ctypes.c_void_p]),
    "pa_threaded_mainloop_stop": (None, [ctypes.c_void_p]),
    "pa_threaded_mainloop_lock": (None, [ctypes.c_void_p]),
    "pa_threaded_mainloop_unlock": (None, [ctypes.c_void_p]),
    "pa_threaded_mainloop_wait": (None, [ctypes.c_void_p]),
    "pa_threaded_mainloop_signal": (None, [ctypes.c_void_p, ctypes.c_int]),
    "pa_threaded_mainloop_get_api": (ctypes.c_void_p, [ctypes.c_void_p]),
    "pa_context_new": (ctypes.c_void_p, [ctypes.c_void_p, ctypes.c_char_p]),
    "pa_context_unref": (None, [ctypes.c_void_p]),
    "pa_context_connect": (ctypes.c_int, [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_void_p]),
    "pa_context_disconnect": (None, [ctypes.c_void_p]),
    "pa_context_get_state": (ctypes.c_int, [ctypes.c_void_p]),
    "pa_context_set_state_callback": (None, [ctypes.c_void_p, _STATE_CB, ctypes.c_void_p]),
    "pa_context_errno": (ctypes.c_int, [ctypes.c_void_p]),
    "pa_strerror": (ctypes.c_char_p, [ctypes.c_int]),
    "pa_stream_new": (ctypes.c_void_p, [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_void_p, ctypes.c_void_p]),
    "pa_stream_unref": (None, [ctypes.c_void_p]),
    "pa_stream_connect_playback": (
        ctypes.c_int,
        [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p],
    ),
    "pa_stream_disconnect": (ctypes.c_int, [ctypes.c_void_p]),
    "pa_stream_get_state": (ctypes.c_int, [ctypes.c_void_p]),
    "pa_stream_set_state_callback": (None, [ctypes.c_void_p, _STATE_CB, ctypes.c_void_p]),
    "pa_stream_set_write_callback": (None, [ctypes.c_void_p, _REQUEST_CB, ctypes.c_void_p]),
    "pa_stream_set_underflow_callback": (None, [ctypes.c_void_p, _NOTIFY_CB, ctypes.c_void_p]),
    "pa_stream_write": (
        ctypes.c_int,
        [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p, ctypes.c_int64, ctypes.c_int],
    ),
    "pa_stream_writable_size": (ctypes.c_size_t, [ctypes.c_void_p]),
    "pa_stream_get_time": (ctypes.c_int, [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint64)]),
    "pa_stream_get_device_name": (ctypes.c_char_p, [ctypes.c_void_p]),
}


def _load() -> ctypes.CDLL:
    name = ctypes.util.find_library("pulse") or "libpulse.so.0"
    try:
        lib = ctypes.CDLL(name)
    except OSError as exc:
        raise PulseError(f"libpulse is not installed ({exc})") from None
    for function, (restype, argtypes) in _SIGNATURES.items():
        getattr(lib, function).restype = restype
        getattr(lib, function).argtypes = argtypes
    return lib


class Connection:
    """A threaded mainloop, a context connected to one server, and one playback stream.

    `on_request(nbytes)` is called on the mainloop's thread (lock held) whenever the
    server has room; it answers with `write`. `on_underflow()` likewise.
    """

    def __init__(
        self,
        rate: int,
        target_seconds: float,
        request_seconds: float,
        on_request: Callable[[int], None],
        on_underflow: Callable[[], None],
        on_failure: Callable[[], None],
        server: str | None = None,
        sink: str | None = None,
        name: str = "mimika",
    ) -> None:
        self.lib = lib = _load()
        self.rate = rate
        self._loop = loop = lib.pa_threaded_mainloop_new()
        self._alive = threading.Lock()
        """Taken to lock the mainloop and to free it: no thread locks a loop being freed."""
        self._context = self._stream = None
        self._ready = False
        """The stream is playing; a state change then is a failure (not our own close)."""
        # kept referenced: libpulse holds only the raw pointers
        self._callbacks = (
            _STATE_CB(lambda *_: lib.pa_threaded_mainloop_signal(loop, 0)),
            _REQUEST_CB(lambda _stream, nbytes, _ud: on_request(int(nbytes))),
            _NOTIFY_CB(lambda *_: on_underflow()),
            _STATE_CB(lambda *_: self._stream_state_changed(loop, on_failure)),
        )
        if not self._loop:
            raise PulseError("cannot make libpulse's mainloop")
        if lib.pa_threaded_mainloop_start(self._loop) < 0:
            lib.pa_threaded_mainloop_free(self._loop)
            self._loop = None
            raise PulseError("cannot start libpulse's mainloop")
        try:
            with self.locked():
                self._connect_context(server, name.encode())
                self._connect_stream(sink, name.encode(), target_seconds, request_seconds)
        except BaseException:
            self.close()
            raise

    def _connect_context(self, server: str | None, name: bytes) -> None:
        lib = self.lib
        self._context = lib.pa_context_new(lib.pa_threaded_mainloop_get_api(self._loop), name)
        lib.pa_context_set_state_callback(self._context, self._callbacks[0], None)
        address = server.encode() if server else None
        if lib.pa_context_connect(self._context, address, CONTEXT_NOAUTOSPAWN, None) < 0:
            raise PulseError(self._last_error("cannot connect to the sound server"))
        while (state := lib.pa_context_get_state(self._context)) != _CONTEXT_READY:
            if state in (_CONTEXT_FAILED, _CONTEXT_TERMINATED):
                raise PulseError(self._last_error("cannot connect to the sound server"))
            lib.pa_threaded_mainloop_wait(self._loop)

    def _connect_stream(self, sink: str | None, name: bytes, target: float, request: float) -> None:
        lib = self.lib
        spec = SampleSpec(FLOAT32LE, self.rate, 1)
        self._stream = lib.pa_stream_new(self._context, name, ctypes.byref(spec), None)
        if not self._stream:
            raise PulseError(self._last_error("cannot create a playback stream"))
        lib.pa_stream_set_state_callback(self._stream, self._callbacks[3], None)
        lib.pa_stream_set_write_callback(self._stream, self._callbacks[1], None)
        lib.pa_stream_set_underflow_callback(self._stream, self._callbacks[2], None)
        # early requests: the sink is set to `request` of latency and asks for that much as soon
        # as it is free, so `target` is this stream's own queue (adjusted latency would split it
        # with the sink, whose part then comes in big blocks and rides out only half the stall)
        attr = BufferAttr(_NO_VALUE, self.bytes(target), _NO_VALUE, self.bytes(request), _NO_VALUE)
        flags = STREAM_INTERPOLATE_TIMING | STREAM_AUTO_TIMING_UPDATE | STREAM_EARLY_REQUESTS
        device = sink.encode() if sink else None
        if lib.pa_stream_connect_playback(self._stream, device, ctypes.byref(attr), flags, None, None) < 0:
            raise PulseError(self._last_error("cannot connect the playback stream"))
        while (state := lib.pa_stream_get_state(self._stream)) != _STREAM_READY:
            if state in (_STREAM_FAILED, _STREAM_TERMINATED):
                raise PulseError(self._last_error(f"sink {sink!r} refused the stream" if sink else "no sink"))
            lib.pa_threaded_mainloop_wait(self._loop)
        self._ready = True

    def _stream_state_changed(self, loop: int, on_failure: Callable[[], None]) -> None:
        self.lib.pa_threaded_mainloop_signal(loop, 0)
        if self._ready and self.failed():
            self._ready = False
            on_failure()

    def _last_error(self, what: str) -> str:
        code = self.lib.pa_context_errno(self._context) if self._context else 0
        reason = self.lib.pa_strerror(code).decode(errors="replace") if code else "unknown error"
        return f"{what}: {reason}"

    def bytes(self, seconds: float) -> int:
        return 4 * max(1, round(seconds * self.rate))

    @contextlib.contextmanager
    def locked(self) -> Iterator[None]:
        """Hold the mainloop's lock (not from inside a callback, which already holds it);
        PulseError once the connection is closed."""
        with self._alive:
            loop = self._loop
            if not loop:
                raise PulseError("the audio stream is closed")
            self.lib.pa_threaded_mainloop_lock(loop)
        try:
            yield
        finally:
            self.lib.pa_threaded_mainloop_unlock(loop)

    # --- with the lock held -------------------------------------------------------------
    def write(self, samples: np.ndarray, at_sample: int) -> None:
        """Put float32 `samples` (a contiguous numpy array) at stream sample `at_sample`,
        replacing what is queued there; libpulse copies them."""
        nbytes = 4 * len(samples)
        data = samples.ctypes.data
        if self.lib.pa_stream_write(self._stream, data, nbytes, None, 4 * at_sample, SEEK_ABSOLUTE) < 0:
            raise PulseError(self._last_error("the sound server refused audio"))

    def writable_bytes(self) -> int:
        """How much the server would take now (what a request callback would have asked)."""
        size = self.lib.pa_stream_writable_size(self._stream)
        return 0 if size in (None, ctypes.c_size_t(-1).value) else int(size)

    def heard_sample(self) -> float | None:
        """Stream sample being heard now (the server's interpolated playback time), or None
        before the first timing update."""
        usec = ctypes.c_uint64()
        if self.lib.pa_stream_get_time(self._stream, ctypes.byref(usec)) < 0:
            return None
        return usec.value * self.rate / 1e6

    def device_name(self) -> str:
        name = self.lib.pa_stream_get_device_name(self._stream)
        return name.decode(errors="replace") if name else "pulse"

    def failed(self) -> bool:
        return self.lib.pa_stream_get_state(self._stream) != _STREAM_READY

    # --- lifetime -----------------------------------------------------------------------
    def close(self) -> None:
        """Disconnect and free everything; safe to call twice, and from any thread."""
        lib = self.lib
        with self._alive:
            loop, self._loop = self._loop, None  # from now on locked() refuses
        if not loop:
            return
        lib.pa_threaded_mainloop_lock(loop)  # waits for whoever holds it now
        try:
            self._ready = False
            if self._stream:
                lib.pa_stream_set_write_callback(self._stream, _REQUEST_CB(), None)
                lib.pa_stream_disconnect(self._stream)
                lib.pa_stream_unref(self._stream)
            if self._context:
                lib.pa_context_disconnect(self._context)
                lib.pa_context_unref(self._context)
            self._stream = self._context = None
        finally:
            lib.pa_threaded_mainloop_unlock(loop)
        lib.pa_threaded_mainloop_stop(loop)
        lib.pa_threaded_mainloop_free(loop)
