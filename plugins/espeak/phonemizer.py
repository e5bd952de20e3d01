"""espeak's phonemes for other plugins: the registry's "phonemizer" named "espeak"."""

from __future__ import annotations

from mimika.pipeline.api import ConfigError

from . import binding
from .synth import check_not_consuming


class EspeakPhonemizer:
    """The process-wide libespeak-ng's text_to_phonemes, under its lock; it refuses, rather
    than deadlocks, on a thread that is still iterating an espeak synthesis."""

    def __init__(self) -> None:
        self._engine = binding.engine()

    def has_voice(self, voice: str) -> bool:
        check_not_consuming("espeak phonemes")
        with binding.LOCK:
            try:
                self._engine.set_voice(voice)
            except ConfigError:
                return False
        return True

    def phonemes(self, text: str, voice: str, ipa: bool = False) -> list[str]:
        check_not_consuming("espeak phonemes")
        with binding.LOCK:
            self._engine.set_voice(voice)
            return self._engine.text_to_phonemes(text, ipa)
