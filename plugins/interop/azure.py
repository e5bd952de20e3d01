"""Azure Speech viseme events: a JSON list of {"audioOffset": ticks, "visemeId": 0-21}.

Ticks are 100 ns. The SDKs' spellings AudioOffset/VisemeId and audio_offset/
viseme_id are accepted too, as is one event object per line (a log of the
VisemeReceived callback). Each viseme lasts until the next event; the last one
(Azure closes with 0, silence) lasts no time. Ids map through sets.from_azure.
"""

from __future__ import annotations

import json
from pathlib import Path

from mimika.pipeline.api import ConfigError, Event, Transcript, Viseme, events_end, load_json_line
from mimika.pipeline.api import visemes as sets

from .alphabets import converted
from .common import (
    EventBudget,
    check_order,
    line_of,
    lines,
    load_json,
    number,
    read_text,
    run_visemes,
    sort_events,
    time_value,
    write_text_atomic,
)

TICKS_PER_SECOND = 10_000_000
OFFSET_KEYS = ("audioOffset", "AudioOffset", "audio_offset")
ID_KEYS = ("visemeId", "VisemeId", "viseme_id")


def _field(record: dict, keys: tuple[str, ...], where: str) -> object:
    for key in keys:
        if key in record:
            return record[key]
    raise ConfigError(f"{where}: viseme event has no '{keys[0]}'")


def _records(text: str, path: Path) -> list[tuple[object, int]]:
    """(record, line) for a JSON list, or for JSON Lines."""
    stripped = text.lstrip()
    if stripped.startswith("[") or not stripped:
        data = load_json(text, path)
        if not isinstance(data, list):
            raise ConfigError(f"{path}:1: expected a JSON list of viseme events")
        return [(record, line_of(record)) for record in data]
    budget = EventBudget(path)
    records: list[tuple[object, int]] = []
    for number_, line in enumerate(lines(text), 1):
        if line.strip():
            budget.take(f"{path}:{number_}")  # before the parse: the list would fill the memory first
            records.append((load_json_line(line, path, number_), number_))
    return records


class AzureVisemes:
    """Reads and writes Azure viseme events (`.azure.json`)."""

    name = "azure-visemes"
    extensions: tuple[str, ...] = (".azure.json",)
    can_write = True

    def read(self, path: Path) -> Transcript:
        path = Path(path)
        offsets: list[tuple[float, str, str]] = []
        previous: float | None = None
        records = _records(read_text(path), path)
        EventBudget(path).take(f"{path}:{records[-1][1] if records else 1}", len(records))  # a JSON list's
        for record, line in records:
            where = f"{path}:{line}"
            if not isinstance(record, dict):
                raise ConfigError(f"{where}: a viseme event must be an object with audioOffset and visemeId")
            start = time_value(_field(record, OFFSET_KEYS, where), where, "audioOffset", TICKS_PER_SECOND)
            raw_id = number(_field(record, ID_KEYS, where), where, "visemeId")
            if raw_id != int(raw_id):
                raise ConfigError(f"{where}: visemeId must be a whole number 0-21, got {raw_id:g}")
            check_order(start, previous, where)
            previous = start
            offsets.append((start, converted(sets.from_azure, int(raw_id), where), where))
        events: list[Event] = []
        for i, (start, name, _where) in enumerate(offsets):
            end = offsets[i + 1][0] if i + 1 < len(offsets) else start
            events.append(Viseme(start, end, name))
        return Transcript(
            events=sort_events(events), alphabet="viseme", timing="recorded", duration=events_end(events)
        )

    def write(self, transcript: Transcript, path: Path) -> None:
        write_text_atomic(Path(path), json.dumps(azure_events(transcript), indent=1) + "\n")


def azure_events(transcript: Transcript) -> list[dict[str, int]]:
    """One event per viseme change; a gap between visemes, and the end, get viseme 0 (silence)."""
    out: list[dict[str, int]] = []
    t = 0.0

    def emit(seconds: float, viseme_id: int) -> None:
        ticks = round(seconds * TICKS_PER_SECOND)
        if out and out[-1]["audioOffset"] == ticks:
            out[-1]["visemeId"] = viseme_id
        else:
            out.append({"audioOffset": ticks, "visemeId": viseme_id})

    visemes = run_visemes(transcript)
    for event in visemes:
        if event.start > t and out:
            emit(t, 0)
        emit(max(event.start, t), sets.to_azure(event.name))
        t = max(t, event.end)
    end = max(transcript.end_time(), t)
    if not (out and out[-1]["visemeId"] == 0 and out[-1]["audioOffset"] == round(end * TICKS_PER_SECOND)):
        emit(end, 0)
    return out
