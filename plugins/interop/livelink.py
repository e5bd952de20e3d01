"""Live Link Face CSV (Epic's iPhone app): one row per frame of ARKit blendshape weights.

Header `Timecode,BlendShapeCount,EyeBlinkLeft,...,JawOpen,...,HeadYaw,...,RightEyeRoll`;
each row a timecode `HH:MM:SS:FF.fff` (FF the frame, with its fraction, at the take's
frame rate) and the weights. The CSV does not state the rate: unless told, it is the
lowest common rate (24, 25, 30, 48, 50, 60, 120) above every frame number in the file,
60 for a take under a second. Times are made relative to the first row. The head and eye rotation columns are left out: their
units are the app's, not documented, and the eyeLook* weights already turn the lids.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

from mimika.pipeline.api import ConfigError, check_media_seconds

from .arkit import Curves, build_curves, ict_names, is_dropped, warn_unknown, weight
from .common import EventBudget, check_order, lines, read_text

DEFAULT_FPS = 60.0
RATES = (24.0, 25.0, 30.0, 48.0, 50.0, 60.0, 120.0)
ROTATIONS = frozenset(
    f"{part}{axis}" for part in ("Head", "LeftEye", "RightEye") for axis in ("Yaw", "Pitch", "Roll")
)
"""Columns read past: rotations, not blendshapes."""
TIMECODE = re.compile(r"^(\d+):(\d{2}):(\d{2})[:;](\d+(?:\.\d*)?)$")
DAY = 86400.0


def timecode(text: str, where: str) -> tuple[float, float]:
    """(whole seconds since midnight, frame) of an `HH:MM:SS:FF.fff` timecode."""
    match = TIMECODE.match(text.strip())
    if match is None:
        raise ConfigError(f"{where}: timecode {text.strip()!r} is not HH:MM:SS:FF.fff")
    hours, minutes, seconds, frame = int(match[1]), int(match[2]), int(match[3]), float(match[4])
    if minutes >= 60 or seconds >= 60:
        raise ConfigError(f"{where}: timecode {text.strip()!r} has minutes or seconds over 59")
    return hours * 3600.0 + minutes * 60.0 + seconds, frame


def guess_fps(frames: list[float], take_seconds: float) -> float:
    """The lowest common rate above every frame number (60 when the take is too short to tell)."""
    top = max(frames, default=0.0)
    if take_seconds < 1.0:
        return max(DEFAULT_FPS, next((r for r in RATES if r > top), DEFAULT_FPS))
    return next((r for r in RATES if r > top), math.floor(top) + 1.0)


def read_livelink(path: Path, fps: float | None = None) -> Curves:
    """The take's curves, in ICT's channel names; every mistake is `file:line: what`."""
    path = Path(path)
    numbered = ((n, line) for n, line in enumerate(lines(read_text(path)), start=1) if line.strip())
    first = next(numbered, None)
    if first is None:
        raise ConfigError(f"{path}:1: empty file, expected a Live Link Face header (Timecode,...)")
    header = [h.strip() for h in first[1].split(",")]
    if not header or header[0].lower() != "timecode":
        raise ConfigError(f"{path}:{first[0]}: expected a header starting with Timecode, got {header[0]!r}")
    columns: list[tuple[int, str, tuple[str, ...]]] = []
    unknown = []
    for k, name in enumerate(header[1:], start=1):
        if name == "BlendShapeCount" or name in ROTATIONS or is_dropped(name):
            continue
        targets = ict_names(name)
        if targets:
            columns.append((k, name, targets))
        else:
            unknown.append(name)
    warn_unknown(path, unknown)
    budget = EventBudget(path)
    stamps: list[tuple[str, float, float]] = []  # (where, whole seconds, frame)
    rows: list[dict[str, float]] = []
    for number, line in numbered:
        where = f"{path}:{number}"
        budget.take(where)
        cells = line.split(",")
        if len(cells) != len(header):
            raise ConfigError(f"{where}: {len(cells)} columns, the header has {len(header)}")
        whole, frame = timecode(cells[0], where)
        if stamps and whole < stamps[-1][1] - DAY / 2:
            whole += DAY  # the take ran past midnight
        stamps.append((where, whole, frame))
        row: dict[str, float] = {}
        for k, name, targets in columns:
            value = weight(cells[k], where, name)
            for target in targets:
                row[target] = value
        rows.append(row)
    if not stamps:
        raise ConfigError(f"{path}: no frames after the header")
    rate = fps or guess_fps([f for _, _, f in stamps], stamps[-1][1] - stamps[0][1])
    times: list[float] = []
    start = stamps[0][1] + stamps[0][2] / rate
    for where, whole, frame in stamps:
        if frame >= math.ceil(rate):
            raise ConfigError(
                f"{where}: frame {frame:g} at {rate:g} fps (give the take's frame rate: mapper.fps)"
            )
        seconds = whole + frame / rate - start
        check_order(seconds, times[-1] if times else None, where)
        check_media_seconds(seconds, where, "timecode")
        times.append(seconds)
    return build_curves(path, times, rows)
