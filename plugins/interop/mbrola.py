"""MBROLA .pho files: one phoneme per line, `NAME DURATION_MS [POSITION% PITCH_HZ]...`.

Phonemes follow each other, so each starts where the previous ended; `_` is
silence (a gap, no event); `;` starts a comment and a line holding only `#` (a
flush) is skipped. Phonemes are SAMPA, read with alphabet "x-sampa". Pitch points
are checked (pairs, position 0-100 %, pitch > 0 Hz) but not kept: no event
carries pitch. The writer fills gaps with `_` and writes no pitch points.
"""

from __future__ import annotations

from pathlib import Path

from mimika.pipeline.api import ConfigError, Phoneme, Transcript, check_media_seconds

from .common import EventBudget, lines, number, read_text, sort_events, write_text_atomic

SILENCE = "_"


def _ms(text: str, where: str, what: str) -> float:
    return number(text, where, what)


class MbrolaPho:
    """Reads and writes MBROLA's .pho phoneme files."""

    name = "mbrola"
    extensions: tuple[str, ...] = (".pho",)
    can_write = True
    alphabet = "x-sampa"

    def read(self, path: Path) -> Transcript:
        path = Path(path)
        events: list[Phoneme] = []
        clock_ms = 0.0
        budget = EventBudget(path)
        for number_, raw in enumerate(lines(read_text(path)), 1):
            line = raw.split(";", 1)[0].strip()
            if not line or line == "#":
                continue
            where = f"{path}:{number_}"
            budget.take(where)
            fields = line.split()
            if len(fields) < 2:
                raise ConfigError(
                    f"{where}: expected 'phoneme duration_ms [position pitch]...', got {line!r}"
                )
            symbol, duration_text, pitch = fields[0], fields[1], fields[2:]
            duration = _ms(duration_text, where, "duration (ms)")
            if duration < 0:
                raise ConfigError(f"{where}: duration is negative ({duration:g} ms)")
            if len(pitch) % 2:
                raise ConfigError(f"{where}: pitch points come in pairs (position %, Hz); one is missing")
            for i in range(0, len(pitch), 2):
                position = _ms(pitch[i], where, "pitch position (%)")
                hertz = _ms(pitch[i + 1], where, "pitch (Hz)")
                if not 0 <= position <= 100:
                    raise ConfigError(f"{where}: pitch position {position:g} is not between 0 and 100 %")
                if hertz <= 0:
                    raise ConfigError(f"{where}: pitch {hertz:g} Hz is not positive")
            start_ms, clock_ms = clock_ms, clock_ms + duration
            check_media_seconds(clock_ms / 1000.0, where, "the phonemes' end")
            if symbol != SILENCE:
                events.append(Phoneme(start_ms / 1000.0, clock_ms / 1000.0, symbol, self.alphabet))
        return Transcript(
            events=sort_events(events),
            alphabet=self.alphabet,
            timing="recorded",
            duration=clock_ms / 1000.0,
        )

    def write(self, transcript: Transcript, path: Path) -> None:
        write_text_atomic(Path(path), format_pho(transcript))


def _duration(seconds: float) -> str:
    ms = round(seconds * 1000.0, 3)
    return f"{ms:.3f}".rstrip("0").rstrip(".") or "0"


def format_pho(transcript: Transcript) -> str:
    """Phonemes in order; gaps become `_`, overlaps are cut where the next phoneme starts."""
    phones = sorted((e for e in transcript.events if isinstance(e, Phoneme)), key=lambda e: e.start)
    lines = [f"; written by mimika; alphabet {transcript.alphabet}"]
    t = 0.0
    for i, event in enumerate(phones):
        if event.symbol.strip() != event.symbol or not event.symbol or ";" in event.symbol:
            raise ConfigError(f"phoneme {event.symbol!r} cannot be written to a .pho file")
        start = max(event.start, t)
        end = min(event.end, phones[i + 1].start) if i + 1 < len(phones) else event.end
        end = max(end, start)
        if start > t:
            lines.append(f"{SILENCE} {_duration(start - t)}")
        lines.append(f"{event.symbol} {_duration(end - start)}")
        t = end
    total = transcript.end_time()
    if total > t:
        lines.append(f"{SILENCE} {_duration(total - t)}")
    return "\n".join(lines) + "\n"
