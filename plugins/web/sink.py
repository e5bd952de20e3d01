"""The `web` audio sink: paced by the wall clock, as the null sink is, and every chunk it is
given goes to the pages, where an AudioWorklet plays it at its place on the timeline.

The server's clock is the wall-paced one here; the page plays the same samples on its own
audio clock a fixed delay behind it and draws the face for what it hears. An interrupt's
fade is sent too: the page fades what it is playing at once (glue.py, app.js).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

from pydantic import Field

from mimika.pipeline.api import AudioChunk, PacedSink, StageConfig

from .frames import audio_message
from .opus import OpusStream


class WebSink(PacedSink["WebSink.Config"]):
    """Plays nothing here; forwards the audio (16-bit PCM) and interrupts' fades to the page."""

    class Config(StageConfig):
        log: str | None = None
        """Write the block log (sample index, wall-paced DAC time) as JSON lines here on close."""
        codec: Literal["pcm", "opus"] = "pcm"
        """How the audio goes to the page: 16-bit PCM, or Opus (about a tenth of the bytes;
        the page decodes it with WebCodecs in a worker, which Chromium 94 and Firefox 130 have)."""
        bitrate: int = Field(24000, ge=6000, le=256000)
        """Opus bits per second."""

    publish: Callable[[bytes], None] | None = None
    opus: OpusStream | None = None
    on_fade: Callable[[float, float], None] | None = None
    bytes_sent = 0

    @property
    def name(self) -> str:
        return "web"

    def attach(self, publish: Callable[[bytes], None], on_fade: Callable[[float, float], None]) -> None:
        """Send audio through `publish`; `on_fade(start, end)` (media seconds) on interrupts."""
        self.publish, self.on_fade = publish, on_fade
        if self.config.codec == "opus":
            self.opus = OpusStream(publish, self.config.bitrate)

    def _place(self, chunk: AudioChunk) -> None:
        super()._place(chunk)
        if self.opus is not None:
            self.opus.write(chunk.start_sample, chunk.samples, chunk.sample_rate)
        elif self.publish is not None:
            message = audio_message(chunk.start_sample, chunk.sample_rate, chunk.samples)
            self.bytes_sent += len(message)
            self.publish(message)

    def release(self) -> None:
        """The utterance is written: its Opus stream's last packets go out now."""
        super().release()
        if self.opus is not None:
            self.opus.flush()

    def _fade(self, seconds: float) -> int:
        start = self.buffer.cursor if self.buffer is not None else 0
        end = super()._fade(seconds)
        if self.opus is not None:
            self.opus.drop()
        if self.on_fade is not None and self.sample_rate:
            self.on_fade(start / self.sample_rate, end / self.sample_rate)
        return end
