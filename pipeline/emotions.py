"""The emotions a marker may name, and the paper's words for them."""

from __future__ import annotations

EMOTIONS: tuple[str, ...] = ("neutral", "joy", "sadness", "anger", "fear", "disgust", "surprise")

ALIASES: dict[str, str] = {
    "smile": "joy",
    "laughter": "joy",
    "happy": "joy",
    "grief": "sadness",
    "sad": "sadness",
    "angry": "anger",
    "surprised": "surprise",
}


def canonical_emotion(name: str) -> str | None:
    """The canonical name for `name` (case-insensitive), or None if it names no emotion."""
    key = name.strip().lower()
    if key in EMOTIONS:
        return key
    return ALIASES.get(key)


def known_emotion_names() -> list[str]:
    """Every name a marker may use for an emotion: the canonical ones and their aliases."""
    return sorted(set(EMOTIONS) | set(ALIASES))
