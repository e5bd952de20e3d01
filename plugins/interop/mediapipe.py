"""MediaPipe Face Landmarker blendshapes, saved as JSON Lines or as one JSON list of frames.

A frame is `{"timestamp_ms": 33, "blendshapes": [{"categoryName": "jawOpen", "score": 0.4},
...]}`. Accepted spellings, so that a dump of either API's result works: `timestampMs`
for the time; `faceBlendshapes` or `face_blendshapes` for the list; `category_name` for
the name; and the list may hold one list (or `{"categories": [...]}`) per face, of which
the first face is used. A frame with no face (an empty list) is skipped: the curves run
straight from the frame before to the frame after. Times are made relative to the first
frame. JSON Lines errors name the line; a JSON list's name the frame.
"""

from __future__ import annotations

from pathlib import Path

from mimika.pipeline.api import ConfigError

from .arkit import Curves, build_curves, ict_names, is_dropped, warn_unknown, weight
from .common import EventBudget, check_order, lines, load_json, read_text, time_value

TIME_KEYS = ("timestamp_ms", "timestampMs")
LIST_KEYS = ("blendshapes", "faceBlendshapes", "face_blendshapes")
NAME_KEYS = ("categoryName", "category_name")


def read_mediapipe(path: Path) -> Curves:
    """The frames' curves, in ICT's channel names."""
    path = Path(path)
    text = read_text(path)
    if text.lstrip().startswith("["):
        data = load_json(text, path)
        if not isinstance(data, list):
            raise ConfigError(f"{path}:1: expected a list of frames")
        frames = [(f"{path}: frame {i}", frame) for i, frame in enumerate(data, start=1)]
    else:
        frames = []
        for number, line in enumerate(lines(text), start=1):
            if not line.strip():
                continue
            frames.append((f"{path}:{number}", load_json(line, path, number)))
    budget = EventBudget(path)
    times: list[float] = []
    rows: list[dict[str, float]] = []
    unknown: set[str] = set()
    start: float | None = None
    for where, frame in frames:
        budget.take(where)
        if not isinstance(frame, dict):
            raise ConfigError(f"{where}: expected a frame object with timestamp_ms and blendshapes")
        categories = _categories(frame, where)
        if not categories:
            continue
        key = next((k for k in TIME_KEYS if k in frame), None)
        if key is None:
            raise ConfigError(f"{where}: frame has no timestamp_ms")
        clock = time_value(frame[key], where, key, per_second=1000.0)
        start = clock if start is None else start
        check_order(clock - start, times[-1] if times else None, where)
        row: dict[str, float] = {}
        for category in categories:
            if not isinstance(category, dict):
                raise ConfigError(f"{where}: a blendshape must be an object with categoryName and score")
            name = next((category[k] for k in NAME_KEYS if k in category), None)
            if not isinstance(name, str):
                raise ConfigError(f"{where}: a blendshape has no categoryName")
            if "score" not in category:
                raise ConfigError(f"{where}: blendshape {name} has no score")
            targets = ict_names(name)
            if not targets:
                if not is_dropped(name):
                    unknown.add(name)
                continue
            value = weight(category["score"], where, name)
            for target in targets:
                row[target] = value
        times.append(clock - start)
        rows.append(row)
    warn_unknown(path, unknown)
    return build_curves(path, times, rows)


def _categories(frame: dict, where: str) -> list:
    """The frame's blendshape categories (the first face's), or [] for no face."""
    key = next((k for k in LIST_KEYS if k in frame), None)
    if key is None:
        raise ConfigError(f"{where}: frame has no blendshapes (or faceBlendshapes) list")
    found = frame[key]
    if not isinstance(found, list):
        raise ConfigError(f"{where}: {key} must be a list")
    if not found:
        return []
    face = found[0]
    if isinstance(face, dict) and "categories" in face:
        face = face["categories"]
    if isinstance(face, list):
        return face  # one list per face: the first face
    return found
