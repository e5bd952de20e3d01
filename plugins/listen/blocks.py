"""What every source hands the listener: 16 kHz mono int16 blocks with capture times
(the framework's capture contract, pipeline/capture.py, under the listener's names)."""

from __future__ import annotations

from mimika.pipeline.api import CAPTURE_RATE as RATE
from mimika.pipeline.api import CaptureBlock as Block
from mimika.pipeline.api import CaptureSource as Source

FRAME = 160
"""Samples in one 10 ms frame, the listener's unit."""

__all__ = ["FRAME", "RATE", "Block", "Source"]
