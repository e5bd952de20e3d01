"""Names of the FaceTrack channels that mappers write and animators read.

Shared here so that a third-party mapper and the built-in animator agree without
importing each other.
"""

from __future__ import annotations

VISEMES: tuple[str, ...] = (
    "sil", "PP", "FF", "TH", "DD", "kk", "CH", "SS", "nn", "RR", "aa", "E", "ih", "oh", "ou",
)  # fmt: skip
"""The 15 visemes shared by MPEG-4 and Oculus; weights 0..1, summing to about 1."""

EXPRESSIONS: tuple[str, ...] = ("joy", "sadness", "anger", "fear", "disgust", "surprise")
"""Emotion weights 0..1 (neutral is all of them at 0)."""

IDLE: tuple[str, ...] = ("blink", "gaze_x", "gaze_y", "head_yaw", "head_pitch", "head_roll", "breath")
"""blink 0 open .. 1 closed; gaze_x/gaze_y eye rotation in radians (right, up);
head_yaw/pitch/roll in radians; breath 0..1."""

ALL_CHANNELS: tuple[str, ...] = VISEMES + EXPRESSIONS + IDLE
