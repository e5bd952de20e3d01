"""The profile's `live:` section: how the live driver paces frames, buffers audio and interrupts.

Its own module so that the profile code and the CLIs can validate it without the driver.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


class LiveConfig(BaseModel):
    """The profile's `live:` section."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    fps: float | None = Field(None, ge=1.0, le=1000.0)
    """Frames per second of the render loop; None takes the renderer's fps (else 60)."""
    compensation: float | None = None
    """Seconds added to the clock for the pose drawn; None measures render latency each frame."""
    display_latency: float = 0.0
    """Added to the measured compensation: scan-out time after the swap, if known."""
    horizon: float = Field(0.25, ge=0)
    """mapper.advance(now + horizon): how far ahead idle keys are written."""
    history: float = Field(2.0, gt=0)
    """Track keys older than this (seconds before now) are forgotten."""
    buffer_ahead: float = Field(1.0, gt=0)
    """At most this much audio waits in the sink; synthesis pauses beyond it."""
    fade: float = Field(0.02, ge=0, le=0.03)
    """interrupt(): the audio fades out over this long."""
    ease: float = Field(0.15, ge=0)
    """interrupt(): the face eases back to neutral over this long."""
    frame_log: str | None = None
    """JSON lines, one per frame: media time drawn, swap time, media time heard at the swap."""
