"""The `pocketsphinx` listener: PocketSphinx's endpointer finds utterances, its decoder
streams partial hypotheses and gives the final transcript. The en-us acoustic model,
language model and dictionary ship inside the pocketsphinx wheel.

The general language model (`model: default`) takes any English; `phrases` (or a JSGF
`grammar` file) limits it to what an assistant expects, which is much more accurate on
short commands and on synthetic voices (see docs/listening.md for the figures).
Decoding uses PocketSphinx's faster settings by default (`fast`): about a seventh of real
time here, so recognition keeps up on a loaded 2-core machine.
"""

from __future__ import annotations

import re
from typing import Any

from pydantic import Field

from mimika.pipeline.api import BuildContext, ConfigError

from .blocks import RATE
from .endpointed import EndpointedConfig, EndpointedListener

FAST = {"fwdflat": False, "bestpath": False, "maxhmmpf": 3000, "maxwpf": 5, "pl_window": 5, "topn": 2}
"""PocketSphinx's settings for speed (its docs' "faster decoding"): 5-7x less CPU, and on
these tests' speech no more errors."""


class SphinxListener(EndpointedListener["SphinxListener.Config"]):
    class Config(EndpointedConfig):
        phrases: list[str] = Field(default_factory=list)
        """Recognize only these phrases (a grammar of alternatives); empty: any English."""
        grammar: str | None = None
        """A JSGF grammar file instead of the language model."""
        language_model: str | None = None
        """An n-gram language model file (ARPA or binary); default: the wheel's en-us."""
        dictionary: str | None = None
        """A pronunciation dictionary; default: the wheel's CMUdict."""
        fast: bool = True
        """PocketSphinx's faster search settings."""

    def __init__(
        self, config: SphinxListener.Config | None = None, context: BuildContext | None = None
    ) -> None:
        super().__init__(config, context)
        self.decoder = self._decoder()

    def _decoder(self) -> Any:
        from pocketsphinx import Decoder, get_model_path

        cfg = self.config
        options: dict[str, Any] = {
            "samprate": RATE,
            "loglevel": "FATAL",
            "hmm": get_model_path("en-us/en-us"),
        }
        options["dict"] = (
            str(self.context.resolve(cfg.dictionary))
            if cfg.dictionary
            else get_model_path("en-us/cmudict-en-us.dict")
        )
        if cfg.language_model:
            options["lm"] = str(self.context.resolve(cfg.language_model))
        if cfg.fast:
            options |= FAST
        if (cfg.phrases or cfg.grammar) and not cfg.language_model:
            options["lm"] = None
        try:
            decoder = Decoder(**options)
        except (RuntimeError, ValueError) as exc:
            raise ConfigError(f"listener: PocketSphinx refused its models ({exc})") from None
        if cfg.grammar:
            path = self.context.resolve(cfg.grammar)
            if not path.is_file():
                raise ConfigError(f"listener.grammar: {path}: file not found")
            try:
                decoder.add_jsgf_file("grammar", str(path))
            except (RuntimeError, ValueError) as exc:
                raise ConfigError(
                    f"listener.grammar: {path}: not a JSGF grammar PocketSphinx takes ({exc})"
                ) from None
            decoder.activate_search("grammar")
        elif cfg.phrases:
            decoder.add_jsgf_string("phrases", phrase_grammar(cfg.phrases, decoder))
            decoder.activate_search("phrases")
        return decoder

    # --- the decoder ----------------------------------------------------------------------
    def begin_utterance(self) -> None:
        self.decoder.start_utt()

    def feed(self, speech: bytes) -> None:
        self.decoder.process_raw(speech)

    def hypothesis(self) -> str:
        hyp = self.decoder.hyp()
        return hyp.hypstr.strip() if hyp is not None else ""

    def transcript(self) -> str:
        self.decoder.end_utt()
        hyp = self.decoder.hyp()
        return _clean(hyp.hypstr if hyp is not None else "")


_NOISE = re.compile(r"\[\w+\]|<\w+>|\(\d+\)")


def _clean(text: str) -> str:
    """A hypothesis without PocketSphinx's fillers (<sil>, [NOISE]) and alternate marks (2)."""
    return " ".join(_NOISE.sub(" ", text).split())


def phrase_grammar(phrases: list[str], decoder: Any) -> str:
    """A JSGF grammar of `phrases`, each spoken alone, with optional silence around; a word
    the dictionary lacks is a one-line error naming it."""
    alternatives = []
    for i, phrase in enumerate(phrases):
        words = re.findall(r"[a-z']+", phrase.lower())
        if not words:
            raise ConfigError(f"listener.phrases[{i}]: {phrase!r} has no words")
        missing = [w for w in words if decoder.lookup_word(w) is None]
        if missing:
            raise ConfigError(f"listener.phrases[{i}]: '{missing[0]}' is not in the pronunciation dictionary")
        alternatives.append(" ".join(words))
    return (
        "#JSGF V1.0;\ngrammar mimika;\npublic <utterance> = "
        + " | ".join(f"( {a} )" for a in alternatives)
        + " ;\n"
    )
