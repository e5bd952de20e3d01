"""The `sounddevice` sink: a PortAudio callback stream whose clock is the DAC.

The callback hands PortAudio one block from the placed buffer and anchors the clock:
the block's first sample reaches the speaker at `time.outputBufferDacTime`, which
is on the stream's clock (`stream.time`, CLOCK_REALTIME on Linux' ALSA host API);
it is carried over to the monotonic clock with that callback's own `currentTime`,
so the clock is re-anchored to the audio at every block and cannot drift.
"""

from __future__ import annotations

import contextlib
import logging
import os
import threading
import time
from typing import Any, Literal

import numpy as np
from pydantic import Field

from mimika.pipeline.api import BuildContext, PacedSink, PlacedSink, StageConfig, StageError

log = logging.getLogger(__name__)

NULL_HINT = "set audio.use: null in the profile (or --set audio.use=null) to run without sound"


class SounddeviceSink(PlacedSink["SounddeviceSink.Config"]):
    """Plays through PortAudio; `device: auto` falls back to silent wall-clock playback."""

    class Config(StageConfig):
        device: int | str = "auto"
        """"auto" (the default output, or the null sink when there is none), a device
        index, or a substring of a device name as sounddevice.query_devices() lists them."""
        latency: Literal["low", "high"] | float = Field(0.05)
        """Seconds of device buffer (or PortAudio's "low"/"high"); small is quicker, large is safer."""
        blocksize: int = Field(0, ge=0)
        """Frames per callback; 0 lets PortAudio choose (best for the ALSA host API)."""
        warmup_timeout: float = Field(3.0, ge=0)
        """How long open() waits for the stream to run steadily (PulseAudio's ALSA plugin
        stalls for about a second after it starts)."""
        realtime: bool = True
        """Ask for real-time scheduling of the callback thread (ignored where not permitted):
        on a busy machine it is what keeps the host from flagging underflows."""
        log: str | None = None
        """Write the block log (sample index, DAC time) as JSON lines here on close."""

    def __init__(
        self, config: SounddeviceSink.Config | None = None, context: BuildContext | None = None
    ) -> None:
        super().__init__(config, context)
        self._stream: Any = None
        self._scratch = np.zeros(0, np.float32)
        self.callbacks = 0
        self._delay_fallback = 0.0
        self._prioritised = False

    @property
    def name(self) -> str:
        return "sounddevice"

    # --- device selection ---------------------------------------------------------------
    def _resolve_device(self, sd: Any) -> int | None:
        """The output device index, or None when `auto` finds no output device."""
        wanted = self.config.device
        outputs = _output_devices(sd)
        if not outputs:
            _rescan(sd)
            outputs = _output_devices(sd)
        if wanted == "auto":
            default = sd.default.device[1] if isinstance(sd.default.device, (list, tuple)) else -1
            try:
                default = int(default)
            except (TypeError, ValueError):
                default = -1
            if default in outputs:
                return default
            return next(iter(outputs), None)
        if isinstance(wanted, int) or (isinstance(wanted, str) and wanted.isdigit()):
            index = int(wanted)
            if index in outputs:
                return index
        else:
            matches = [i for i, name in outputs.items() if wanted.lower() in name.lower()]
            exact = [i for i in matches if outputs[i].lower() == wanted.lower()]
            if exact or len(matches) == 1:
                return (exact or matches)[0]
            if len(matches) > 1:
                raise StageError(
                    f"audio.device '{wanted}' matches several output devices "
                    f"({', '.join(outputs[i] for i in matches)}); name one exactly or give its index"
                )
        listing = ", ".join(f"{i}: {n}" for i, n in outputs.items()) or "none"
        raise StageError(f"audio.device '{wanted}': no such output device (found: {listing}); {NULL_HINT}")

    # --- PlacedSink -------------------------------------------------------------------------
    def _start(self) -> None:
        try:
            import sounddevice as sd
        except OSError as exc:  # no PortAudio library on this machine
            if self.config.device == "auto":
                return self._fall_back_silently(f"PortAudio is not available ({exc})")
            message = f"audio 'sounddevice': PortAudio is not available ({exc}); {NULL_HINT}"
            raise StageError(message) from None
        device = self._resolve_device(sd)
        if device is None:
            return self._fall_back_silently("no audio output device found")
        self.device_name = str(sd.query_devices(device)["name"])
        self._failed_event = threading.Event()
        try:
            stream = sd.OutputStream(
                samplerate=self.sample_rate,
                channels=1,
                dtype="float32",
                device=device,
                latency=self.config.latency,
                blocksize=self.config.blocksize,
                callback=self._callback,
                finished_callback=self._finished,
            )
        except Exception as exc:  # PortAudioError, ValueError for a rate the device refuses
            message = f"audio device '{self.device_name}' could not open: {exc}; {NULL_HINT}"
            raise StageError(message) from None
        self.latency = float(stream.latency)
        self._delay_fallback = self.latency
        block = self.config.blocksize or max(64, int(self.latency * self.sample_rate / 4))
        self.guard_samples = block
        self._stream = stream
        self._closing = False
        stream.start()
        self._warm_up()
        log.debug("audio: %s, %d Hz, latency %.1f ms", self.device_name, self.sample_rate, 1e3 * self.latency)

    def _fall_back_silently(self, why: str) -> None:
        self._fall_back(PacedSink(None, self.context), why, "device 'auto' plays silently on the null sink")
        self.device_name = "null (fallback)"

    def _warm_up(self) -> None:
        """Wait until the device consumes audio at its real pace, so the first utterance is
        not held by the host's start-up stall. The first device buffer goes in at once, so
        the pace counts only after it, over a window of two buffers."""
        assert self.buffer is not None
        deadline = time.monotonic() + self.config.warmup_timeout
        prefill, window = self.latency * self.sample_rate, max(0.15, 2 * self.latency)
        history: list[tuple[float, int]] = []
        while time.monotonic() < deadline and self.error is None:
            history.append((time.monotonic(), self.buffer.cursor))
            old = [h for h in history if history[-1][0] - h[0] >= window and h[1] >= prefill]
            if old:
                span = history[-1][0] - old[-1][0]
                if (history[-1][1] - old[-1][1]) >= 0.7 * span * self.sample_rate:
                    return
            time.sleep(0.01)

    def _callback(self, outdata: np.ndarray, frames: int, time_info: Any, status: Any) -> None:
        buffer = self.buffer
        now = time.monotonic()
        if buffer is None:
            outdata.fill(0)
            return
        if not self._prioritised:
            self._prioritised = True
            if self.config.realtime:
                _raise_priority()
        if status.output_underflow:
            self.device_underflows += 1
        if len(self._scratch) != frames:
            self._scratch = np.zeros(frames, np.float32)
        start = buffer.read_into(self._scratch)
        outdata[:, 0] = self._scratch
        dac = time_info.outputBufferDacTime
        delay = dac - time_info.currentTime if dac > 0 and time_info.currentTime > 0 else self._delay_fallback
        self.clock.anchor(start, frames, now + delay)
        self.callbacks += 1

    def _finished(self) -> None:
        if not getattr(self, "_closing", True):
            self.error = StageError(f"audio device '{self.device_name}' stopped during playback; {NULL_HINT}")
            if self.buffer is not None:
                self.buffer.wake()

    def _stop(self) -> None:
        stream, self._stream = self._stream, None
        if stream is not None:
            self._closing = True
            try:
                stream.abort()
            except Exception as exc:  # the device may already be gone
                log.debug("audio: abort failed: %s", exc)
            finally:
                stream.close(ignore_errors=True)


def _raise_priority() -> None:
    """Real-time scheduling for the callback thread where the system allows it (a starved
    callback is what makes the host flag underflows on a busy machine); else nothing."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
    except (AttributeError, OSError, PermissionError):
        with contextlib.suppress(AttributeError, OSError, PermissionError):
            os.nice(-5)


def _output_devices(sd: Any) -> dict[int, str]:
    try:
        devices = sd.query_devices()
    except Exception:  # PortAudio not initialised or no host API
        return {}
    return {i: str(d["name"]) for i, d in enumerate(devices) if d["max_output_channels"] > 0}


_rescan_lock = threading.Lock()


def _rescan(sd: Any) -> None:
    """PortAudio lists devices once, at import; an audio server started later (as the tests
    do) is only seen after re-initialising. Safe only while no stream is open, which is
    the case when no output device was found."""
    with _rescan_lock:
        try:
            sd._terminate()
            sd._initialize()
        except Exception as exc:
            log.debug("audio: PortAudio rescan failed: %s", exc)
