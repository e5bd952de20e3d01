"""The espeak synthesizer stage: libespeak-ng, streamed, with exact phoneme/word/mark times.

libespeak-ng is a process-wide singleton (its state is global C data), so every
EspeakSynthesizer in the process shares one engine and one lock
(`binding.LOCK`): one synthesis runs at a time, others wait for it. espeak_Synth
runs in a worker thread in synchronous mode; its callback puts each 60 ms PCM
buffer, with its events, on a small bounded queue that `synthesize()` yields
from, so a long text starts sounding at once and memory stays flat. Closing the
iterator early stops the synthesis.
"""

from __future__ import annotations

import difflib
import queue
import re
import threading
from collections.abc import Iterator
from dataclasses import replace
from typing import Literal

import numpy as np
from pydantic import Field

from mimika.pipeline.api import (
    AudioChunk,
    BuildContext,
    ConfigError,
    Event,
    MarkedText,
    SsmlText,
    StageConfig,
    StageError,
    Synthesizer,
    speakable_text,
)

from . import binding
from .timeline import Timeline, word_anchored_markers

# Times: each event's `sample` field (its exact sample from the start of the message; the
# ms `audio_position` is the same instant rounded), offset onto the chunks' sample line.

_consumers: set[int] = set()
"""Threads now iterating a synthesis: starting a second one there would wait on itself forever."""
_consumers_lock = threading.Lock()


def check_not_consuming(what: str) -> None:
    """Fail at once, rather than deadlock, when this thread is inside a running synthesis."""
    with _consumers_lock:
        if threading.get_ident() in _consumers:
            raise StageError(
                f"{what}: this thread is still iterating another espeak synthesis; libespeak-ng runs one "
                "at a time per process, so finish or close that iterator first"
            )


class EspeakSynthesizer(Synthesizer["EspeakSynthesizer.Config"]):
    """espeak-ng through our own ctypes binding; one synthesis at a time per process (see module doc)."""

    emits = frozenset({"phoneme", "word", "sentence", "mark", "emotion"})
    timing = "exact"

    class Config(StageConfig):
        voice: str = "en-us"
        """A language (en-us, en, uk ...) or voice identifier, optionally +variant (en-us+f3)."""
        rate: int = Field(175, ge=80, le=450)
        """Words per minute."""
        pitch: int = Field(50, ge=0, le=100)
        pitch_range: int = Field(50, ge=0, le=100)
        volume: int = Field(100, ge=0, le=200)
        alphabet: Literal["espeak", "ipa"] = "espeak"
        """Phoneme names: espeak's ASCII mnemonics or IPA."""
        library: str | None = None
        """Path of another libespeak-ng; default is the one in the espeakng-loader wheel."""
        data: str | None = None
        """espeak-ng-data directory for `library` (default: the wheel's, or the library's own)."""
        max_chars: int = Field(500_000, ge=1)
        """Longer texts are refused with an error rather than synthesized for hours."""
        repeatable: bool = True
        """Reload libespeak-ng before each utterance so the same text gives the same samples
        (espeak carries state between utterances otherwise). Costs ~3 ms and ~3 KB of memory
        that dlclose does not give back, per utterance; a long live session may turn it off."""
        queue_chunks: int = Field(16, ge=1, le=1024)
        """How many 60 ms buffers synthesis may run ahead of the consumer."""

    def __init__(
        self, config: EspeakSynthesizer.Config | None = None, context: BuildContext | None = None
    ) -> None:
        super().__init__(config, context)
        cfg = self.config
        library = cfg.library
        if library and "/" in library:  # a path, read relative to the profile; a bare name goes to dlopen
            library = str(self.context.resolve(library))
        data = str(self.context.resolve(cfg.data)) if cfg.data else None
        self.engine = binding.engine(library, data)
        self.sample_rate = self.engine.sample_rate
        self.alphabet = cfg.alphabet
        check_not_consuming("espeak voice check")
        with binding.LOCK:
            self.engine.set_voice(cfg.voice)  # validates the voice now, so `mimika check` catches it
            self._voices = self.engine.voices()  # for the voice picker, read without the lock

    def synthesize(self, text: MarkedText | str) -> Iterator[AudioChunk | Event]:
        """Check the text now (errors raise here), then stream chunks and events lazily."""
        cfg = self.config
        marked = speakable_text(text, cfg.max_chars)
        return self._stream(marked)

    def _stream(self, text: MarkedText) -> Iterator[AudioChunk | Event]:
        cfg = self.config
        check_not_consuming("espeak synthesize()")
        items: queue.Queue = queue.Queue(maxsize=cfg.queue_chunks)
        stop = threading.Event()

        def put(item: object) -> bool:
            while not stop.is_set():
                try:
                    items.put(item, timeout=0.05)
                    return True
                except queue.Full:
                    continue
            return False

        def work() -> None:
            outcome: object = None
            try:
                with binding.LOCK:
                    if cfg.repeatable:
                        self.engine.reload()
                    self.engine.set_voice(cfg.voice)
                    self.engine.set_prosody(cfg.rate, cfg.pitch, cfg.volume, cfg.pitch_range)
                    for section in sections(text):
                        by_word = word_anchored_markers(section)
                        ssml = section.to_ssml(omit=by_word)
                        if stop.is_set() or not put((section, ssml, by_word)):
                            break
                        self.engine.synth(
                            ssml.ssml, lambda pcm, raw: put((pcm, raw)), ssml=True, ipa=cfg.alphabet == "ipa"
                        )
            except Exception as exc:  # handed to the consumer, which raises it in its own thread
                outcome = exc
            put(outcome if outcome is not None else _DONE)

        me = threading.get_ident()
        with _consumers_lock:
            _consumers.add(me)
        worker = threading.Thread(target=work, name="espeak-synth", daemon=True)
        worker.start()
        timeline = Timeline(text, _EMPTY_SSML, self.sample_rate, self.alphabet)
        try:
            while True:
                item = items.get()
                if item is _DONE:
                    break
                if isinstance(item, Exception):
                    if isinstance(item, (ConfigError, StageError)):
                        raise item
                    raise StageError(f"espeak synthesis failed: {type(item).__name__}: {item}")
                if isinstance(item[0], MarkedText):
                    timeline.begin(*item)
                    continue
                yield from timeline.feed(*item)
            yield from timeline.finish()
        finally:
            stop.set()
            worker.join()
            with _consumers_lock:
                _consumers.discard(me)

    def voices(self) -> list[binding.VoiceInfo]:
        with binding.LOCK:
            return self.engine.voices()

    # --- VoiceChoice (pipeline/capabilities.py): the page's voice picker ---------------------

    # These never take binding.LOCK, which a synthesis holds to its end: the server's event
    # loop asks them between utterances and during them alike.

    def voice_names(self) -> list[str]:
        """Each voice by its first language, as `mimika voices` lists them (en-us, uk ...)."""
        return sorted({v.languages[0] if v.languages else v.identifier for v in self._voices})

    def current_voice(self) -> str:
        return self.config.voice

    def use_voice(self, name: str) -> None:
        """The voice's name is checked here (a +variant where the next utterance is spoken)."""
        base = name.partition("+")[0].lower()
        known = {n.lower() for v in self._voices for n in (*v.languages, v.identifier)}
        if base not in known:
            close = difflib.get_close_matches(base, sorted(known), n=5, cutoff=0.5)
            hint = f"; close matches: {', '.join(close)}" if close else ""
            raise ConfigError(f"espeak has no voice '{name}'{hint} (`mimika voices` lists them all)")
        self.config = self.Config.model_validate({**self.config.model_dump(), "voice": name})


_DONE = object()
_EMPTY_SSML = SsmlText("", ())

SECTION_CHARS = 3000
"""A long text goes to espeak in sentence-aligned sections of about this many characters, so
that its SSML is built as synthesis proceeds and the first audio comes at once."""
_SENTENCE_END = re.compile(r"[.!?…]+[\"')\]]*\s+|\n\s*\n\s*")


def sections(text: MarkedText, size: int | None = None) -> Iterator[MarkedText]:
    """`text` cut after sentence ends (never inside an <emphasis>/<prosody> span) into parts."""
    size = size or SECTION_CHARS
    length = len(text.text)
    if length <= size:
        yield text
        return
    inside = np.zeros(length + 1, dtype=np.int32)
    for span in text.spans:
        inside[span.start + 1 : span.end] += 1  # a cut at i is inside when start < i < end
    ends = [m.end() for m in _SENTENCE_END.finditer(text.text) if not inside[m.end()]]
    start, cursor = 0, 0
    while start < length:
        limit = start + size
        if limit >= length:
            cut = length
        else:
            while cursor < len(ends) and ends[cursor] <= limit:
                cursor += 1
            best = ends[cursor - 1] if cursor and ends[cursor - 1] > start else None
            cut = best if best is not None else _fallback_cut(text.text, start, limit, inside)
        yield _slice(text, start, cut, final=cut >= length)
        start = cut


def _fallback_cut(plain: str, start: int, limit: int, inside: np.ndarray) -> int:
    """No sentence end in reach: cut at the last space outside spans, else at the first point after
    `limit` that is outside every span."""
    space = plain.rfind(" ", start + 1, limit)
    while space > start and inside[space + 1]:
        space = plain.rfind(" ", start + 1, space)
    if space > start:
        return space + 1
    free = np.flatnonzero(inside[limit:] == 0)
    return limit + int(free[0]) if len(free) else len(plain)


def _slice(text: MarkedText, start: int, end: int, final: bool) -> MarkedText:
    """Characters [start, end) of `text`, with its markers and spans, still pointing at the source."""
    markers = tuple(
        replace(m, position=m.position - start)
        for m in text.markers
        if start <= m.position < end or (final and m.position == end)
    )
    spans = tuple(
        replace(s, start=s.start - start, end=s.end - start) for s in text.spans if start <= s.start < end
    )
    offsets = text.source_offsets[start : end + 1] if text.source_offsets else tuple(range(start, end + 1))
    return MarkedText(text.source, text.text[start:end], markers, spans, offsets)
