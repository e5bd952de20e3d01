"""`video`: offscreen frames encoded to MP4 (H.264 + AAC) or WebM (VP9 + Opus) with the audio."""

from __future__ import annotations

import sys
from fractions import Fraction
from pathlib import Path
from typing import Literal

import av
import numpy as np
from pydantic import Field

from mimika.pipeline.api import ConfigError, Mesh, Renderer, Scene, StageError

from .camera import ViewConfig
from .encode import FORMATS, Encoder, EncoderSettings
from .files import check_output_file
from .offscreen import Offscreen


def frame_rate(fps: float) -> Fraction:
    """30 -> 30/1, 29.97 -> 30000/1001: the exact rational the container's time base takes."""
    return Fraction(fps).limit_denominator(1001)


class VideoRenderer(Renderer["VideoRenderer.Config"]):
    writes_file = True

    class Config(ViewConfig):
        path: Path = Path("out.mp4")
        """.mp4/.m4v/.mov/.mkv: H.264 + AAC; .webm: VP9 + Opus."""
        preset: Literal[
            "ultrafast", "superfast", "veryfast", "faster", "fast", "medium", "slow", "slower", "veryslow"
        ] = "ultrafast"
        """libx264 speed preset (ultrafast .. veryslow). Measured here at 640x640, crf 20:
        ultrafast 2.1 ms/frame, 43.3 dB PSNR, 0.6 Mbit/s; veryfast 3.6 ms, 42.4 dB, 0.14 Mbit/s:
        the same picture for 1.5 ms less CPU a frame, at 4x the (still small) bitrate."""
        tune: Literal["animation", "film", "grain", "stillimage", "fastdecode", "zerolatency"] | None = (
            "animation"
        )
        crf: int = Field(20, ge=0, le=51)
        """Constant quality, lower is better (H.264 scale; VP9 uses crf + 12)."""
        threads: int = Field(0, ge=0)
        """Encoder threads; 0 lets the codec choose."""
        audio_bitrate: int = Field(128_000, ge=8_000)
        queue: int = Field(6, ge=1, le=120)
        """Frames that may wait for the encoder."""

    def open(self, scene: Scene) -> None:
        config: VideoRenderer.Config = self.config
        self.path = check_output_file(self.context.resolve(config.path), tuple(FORMATS))
        w, h = config.size
        if w % 2 or h % 2:
            raise ConfigError(f"renderer.size: {w}x{h} must be even on both sides for yuv420p video")
        self.expected_frames = int(scene.duration * config.fps + 1e-6) if scene.duration else 0
        self.drawn = 0
        self.offscreen: Offscreen | None = Offscreen(scene.parts, config, moving=True)
        self.pending = False
        """The frame drawn last is not read yet: the next draw reads it first."""
        settings = EncoderSettings(
            size=(w, h),
            fps=frame_rate(config.fps),
            preset=config.preset,
            tune=config.tune,
            crf=config.crf,
            threads=config.threads,
            audio_bitrate=config.audio_bitrate,
            queue_size=config.queue,
        )
        try:
            self.encoder: Encoder | None = Encoder(self.path, settings, scene.audio)
        except BaseException:
            self.offscreen.release()
            raise

    def draw(self, mesh: Mesh, time: float) -> None:
        """Read the previous frame, which the rasterizer threads drew while the caller posed
        this one, then queue this frame's triangles and return: its rasterizing overlaps the
        next pose. (Queued first, the read waited for both: llvmpipe's read of one target
        finishes everything queued. Measured: 12.9 against 14.5 ms a frame.)"""
        assert self.offscreen is not None, "draw() after close()"
        self._send_pending()
        self.offscreen.render(mesh)
        self.pending = True
        self.drawn += 1

    def _send_pending(self) -> None:
        if not self.pending:
            return
        assert self.offscreen is not None  # a pending frame is read before the release
        w, h = self.config.size
        frame = av.VideoFrame(w, h, "rgb24")
        plane = frame.planes[0]
        if plane.line_size == w * 3:
            self.offscreen.read_into(plane)  # straight into the frame PyAV encodes
        else:
            image = np.empty((h, w, 3), dtype=np.uint8)
            self.offscreen.read_into(image)
            frame = av.VideoFrame.from_ndarray(image, format="rgb24")
        self.pending = False
        assert self.encoder is not None, "a frame drawn after close()"
        self.encoder.put(frame)

    def abort(self) -> None:
        """Drop the output: nothing is left under the final name."""
        encoder = getattr(self, "encoder", None)
        if encoder is not None:
            encoder.abort()
            self.encoder = None
        self._release()

    def close(self) -> None:
        encoder = getattr(self, "encoder", None)
        if encoder is None:
            return
        if sys.exc_info()[0] is not None:  # closed while an error propagates: the file is incomplete
            self.abort()
            return
        if self.drawn < self.expected_frames:
            self.abort()
            raise StageError(
                f"video: only {self.drawn} of {self.expected_frames} frames were drawn; "
                f"'{self.path}' not written"
            )
        try:
            self._send_pending()
        except BaseException:
            self.abort()
            raise
        self.encoder = None
        try:
            encoder.finish()
        finally:
            self._release()

    def _release(self) -> None:
        offscreen = getattr(self, "offscreen", None)
        if offscreen is not None:
            offscreen.release()
            self.offscreen = None
