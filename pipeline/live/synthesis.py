"""One utterance's synthesis stream as the live driver reads it, its errors sorted by whose they are.

A ConfigError or StageError that the synthesizer raises is about this text (only markers,
nothing it can say): it comes out as UtteranceFailed, and only this utterance fails.
Audio at a rate other than the session's is the synthesizer misconfigured for every
utterance: a plain StageError, which stops the driver (as anything else it raises does).
"""

from __future__ import annotations

from collections.abc import Generator

from ..errors import ConfigError, MimikaError, StageError
from ..events import AudioChunk, Event
from ..stages import Synthesizer
from ..text import MarkedText


class UtteranceFailed(Exception):
    """The synthesizer refused one utterance; `error` is what it raised."""

    def __init__(self, error: MimikaError) -> None:
        super().__init__(str(error))
        self.error = error


def synthesis_stream(
    synthesizer: Synthesizer, text: MarkedText, sample_rate: int
) -> Generator[AudioChunk | Event, None, None]:
    """The synthesizer's items for `text`; the synthesizer's stream is closed when this one is."""
    stream = None
    try:
        try:
            stream = synthesizer.synthesize(text)
            items = iter(stream)
        except (ConfigError, StageError) as exc:
            raise UtteranceFailed(exc) from exc
        while True:
            try:
                item = next(items)
            except StopIteration:
                return
            except (ConfigError, StageError) as exc:
                raise UtteranceFailed(exc) from exc
            if isinstance(item, AudioChunk) and item.sample_rate != sample_rate:
                raise StageError(f"synthesizer gave {item.sample_rate} Hz audio, not {sample_rate} Hz")
            yield item
    finally:
        close = getattr(stream, "close", None)
        if close is not None:
            close()
