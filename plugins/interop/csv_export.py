"""Per-frame channel weights as CSV, for tools that key blend shapes from a table
(Blender drivers, Unreal curve tables, a spreadsheet).

Columns: `time` (seconds), the canonical visemes by name (sil, PP, FF, ...), the
emotions (joy, sadness, ...), blink, then any other channel the track has (gaze,
head, breath). A required column the track lacks is written as 0.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from mimika.pipeline.api import EXPRESSIONS, VISEMES, ConfigError, FaceTrack, atomic_output

REQUIRED: tuple[str, ...] = (*VISEMES, *EXPRESSIONS, "blink")


def channel_columns(track: FaceTrack) -> list[str]:
    return list(REQUIRED) + [c for c in track.channels if c not in REQUIRED]


def frame_count(fps: float, duration: float) -> int:
    """Frames at i/fps for every i with i/fps <= duration (at least one, at t = 0)."""
    return math.floor(duration * fps + 1e-9) + 1


def write_channel_csv(track: FaceTrack, path: Path, fps: float, duration: float) -> None:
    """Sample `track` at i/fps from 0 to `duration` and write one row per frame, atomically."""
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
        raise ConfigError(f"--fps must be a positive number, got {fps!r}")
    if not (math.isfinite(duration) and duration >= 0):
        raise ConfigError(f"duration must be a finite number >= 0, got {duration!r}")
    path = Path(path)
    columns = channel_columns(track)
    source = [track.index.get(name, -1) for name in columns]
    values = np.empty(len(track.channels), dtype=np.float64)
    with atomic_output(path) as tmp, tmp.open("w", encoding="utf-8", newline="") as out:
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow(["time", *columns])
        for i in range(frame_count(fps, duration)):
            t = i / fps
            track.sample(t, values)
            row = [f"{t:.6f}"]
            row += [_weight(values[j]) if j >= 0 else "0.0000" for j in source]
            writer.writerow(row)


def _weight(value: float) -> str:
    text = f"{value:.4f}"
    return "0.0000" if text == "-0.0000" else text
