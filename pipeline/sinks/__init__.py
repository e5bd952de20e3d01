"""The toolkit audio sink plugins build on: sinks placed on a clock they own (PlacedSink) or
paced by the wall clock (PacedSink), and the playback buffer and clocks behind them."""

from .placed import PacedSink, PlacedSink, PlayedObserver
from .playback import DacClock, PlaybackBuffer, WallPacer, fade_ramp

__all__ = [
    "DacClock",
    "PacedSink",
    "PlacedSink",
    "PlaybackBuffer",
    "PlayedObserver",
    "WallPacer",
    "fade_ramp",
]
