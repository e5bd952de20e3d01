"""The live driver: utterances spoken as they come, the face drawn at the sample being heard.

Its parts, one module each: the driver (threads, queue, timeline), the Utterance handle,
the `live:` config, the frame loop, the callbacks' thread, the cues raised when the audio
clock reaches them, the sink as the driver sees it (output), the synthesizer's stream
with its errors sorted (synthesis), and the ease-back track drawn after an interrupt.
"""

from .config import LiveConfig
from .driver import LiveDriver
from .utterance import Utterance

__all__ = ["LiveConfig", "LiveDriver", "Utterance"]
