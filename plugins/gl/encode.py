"""Muxing frames and audio into MP4 (H.264 + AAC) or WebM (VP9 + Opus) with PyAV,
in a thread beside the renderer so that drawing and encoding use both cores."""

from __future__ import annotations

import contextlib
import os
import queue
import threading
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import av
import numpy as np

from mimika.pipeline.api import AudioTrack, MimikaError, StageError, signals_deferred

from .files import temporary_sibling


@dataclass(frozen=True)
class Format:
    video_codec: str
    audio_codec: str
    audio_rate: int | None
    """Fixed output sample rate (Opus takes 48 kHz only), or None to keep the input's."""


FORMATS: dict[str, Format] = {
    ".mp4": Format("libx264", "aac", None),
    ".m4v": Format("libx264", "aac", None),
    ".mov": Format("libx264", "aac", None),
    ".mkv": Format("libx264", "aac", None),
    ".webm": Format("libvpx-vp9", "libopus", 48000),
}

_DONE = object()


@dataclass(frozen=True)
class EncoderSettings:
    size: tuple[int, int]
    fps: Fraction
    preset: str = "ultrafast"
    tune: str | None = "animation"
    crf: int = 20
    threads: int = 0
    audio_bitrate: int = 128_000
    queue_size: int = 6


class Encoder:
    """Takes rgb24 VideoFrames in order; audio is cut into the same timeline per frame,
    padded with silence or trimmed so both streams end together."""

    def __init__(self, path: Path, settings: EncoderSettings, audio: AudioTrack | None) -> None:
        self.path = path
        self.settings = settings
        self.format = FORMATS[path.suffix.lower()]
        self.frames = 0
        self._queue: queue.Queue = queue.Queue(maxsize=settings.queue_size)
        self._error: BaseException | None = None
        self._audio_pos = 0
        self._audio_rate = audio.sample_rate if audio is not None else 0
        self._thread = threading.Thread(target=self._run, name="mimika-encoder", daemon=True)
        self.tmp: Path | None = None
        try:
            with signals_deferred():  # SIGTERM inside mkstemp would lose the new file's name
                self.tmp = temporary_sibling(path)
            self.container: av.container.OutputContainer | None = av.open(
                str(self.tmp), mode="w", format=_muxer(path)
            )
            self.video = self._add_video()
            self.audio: av.AudioStream | None = None
            self._samples: np.ndarray | None = None
            if audio is not None:
                self.audio, self._samples = self._add_audio(audio)
            self._thread.start()
        except BaseException as exc:  # SIGTERM or Ctrl-C too (start() waits): the .part file goes
            self.abort()
            if not isinstance(exc, Exception) or isinstance(exc, MimikaError):
                raise
            raise StageError(f"cannot start encoding '{path}': {exc}") from None

    def _add_video(self) -> av.VideoStream:
        s = self.settings
        assert self.container is not None
        stream = self.container.add_stream(self.format.video_codec, rate=s.fps)
        assert isinstance(stream, av.VideoStream)  # a video codec's name gives a video stream
        stream.width, stream.height = s.size
        stream.pix_fmt = "yuv420p"
        stream.time_base = 1 / s.fps
        stream.codec_context.time_base = 1 / s.fps
        stream.thread_type = "AUTO"
        stream.codec_context.thread_count = s.threads
        options: dict[str, object]  # the type of PyAV's Stream.options
        if self.format.video_codec == "libx264":
            options = {"preset": s.preset, "crf": str(s.crf)}
            if s.tune:
                options["tune"] = s.tune
        else:  # VP9: constant quality, realtime speed settings
            options = {"crf": str(min(63, s.crf + 12)), "b": "0", "deadline": "realtime", "cpu-used": "8"}
            options["row-mt"] = "1"
        stream.options = options
        return stream

    def _add_audio(self, audio: AudioTrack) -> tuple[av.AudioStream, np.ndarray]:
        rate = self.format.audio_rate or int(audio.sample_rate)
        assert self.container is not None
        stream = self.container.add_stream(self.format.audio_codec, rate=rate)
        assert isinstance(stream, av.AudioStream)  # an audio codec's name gives an audio stream
        stream.layout = "mono"
        stream.bit_rate = self.settings.audio_bitrate
        samples = np.asarray(audio.samples, dtype=np.float32).reshape(-1)
        return stream, samples

    def put(self, frame: av.VideoFrame) -> None:
        """Queue the next frame (blocks while the encoder is `queue_size` frames behind)."""
        self._raise_if_failed()
        while True:
            try:
                self._queue.put(frame, timeout=0.5)
                return
            except queue.Full:
                self._raise_if_failed()

    def finish(self) -> None:
        """Flush both streams and move the file to its final name."""
        self._queue.put(_DONE)
        self._thread.join()
        self._raise_if_failed()
        assert self.tmp is not None  # set before the thread could start
        os.replace(self.tmp, self.path)

    def abort(self) -> None:
        """Stop without leaving a file (an error upstream, an interrupted run)."""
        if self._thread.is_alive():
            self._error = self._error or StageError("encoding aborted")
            with contextlib.suppress(queue.Full):
                self._queue.put_nowait(_DONE)
            self._thread.join()
        self._discard()

    def _raise_if_failed(self) -> None:
        if self._error is not None:
            error = self._error
            self._discard()
            if isinstance(error, StageError):
                raise error
            raise StageError(f"encoding '{self.path}' failed: {error}") from None

    def _discard(self) -> None:
        container = getattr(self, "container", None)
        if container is not None:
            with contextlib.suppress(Exception):  # already broken; the file goes anyway
                container.close()
            self.container = None
        if self.tmp is not None:
            self.tmp.unlink(missing_ok=True)

    # encoder thread

    def _run(self) -> None:
        container = self.container
        if container is None:  # discarded before this thread ran: a signal during start-up
            return
        try:
            while True:
                frame = self._queue.get()
                if frame is _DONE or self._error is not None:
                    break
                frame.pts = self.frames
                container.mux(self.video.encode(frame))
                self.frames += 1
                self._write_audio_until(self.frames)
            if self._error is None:
                container.mux(self.video.encode(None))
                self._write_audio_until(self.frames, flush=True)
                container.close()
                self.container = None
        except BaseException as exc:  # handed to the rendering thread
            self._error = exc
            while not self._queue.empty():  # unblock a waiting put()
                self._queue.get_nowait()

    def _write_audio_until(self, frames: int, flush: bool = False) -> None:
        if self.audio is None:
            return
        assert self.container is not None and self._samples is not None  # set with self.audio
        end = round(frames * self._audio_rate / self.settings.fps)
        if end > self._audio_pos:
            chunk = self._samples[self._audio_pos : end]
            if len(chunk) < end - self._audio_pos:  # pad with silence past the audio's end
                chunk = np.concatenate([chunk, np.zeros(end - self._audio_pos - len(chunk), np.float32)])
            frame = av.AudioFrame.from_ndarray(chunk[None, :], format="flt", layout="mono")
            frame.sample_rate = self._audio_rate
            frame.pts = self._audio_pos
            frame.time_base = Fraction(1, self._audio_rate)
            self._audio_pos = end
            self.container.mux(self.audio.encode(frame))
        if flush:
            self.container.mux(self.audio.encode(None))


def _muxer(path: Path) -> str:
    return {".webm": "webm", ".mkv": "matroska", ".mov": "mov"}.get(path.suffix.lower(), "mp4")
