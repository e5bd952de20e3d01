"""Emotion channels: each Emotion event ramps the face to a new expression and holds it.

The paper's weighted morphing: an emotion at intensity w moves the face w of the
way to its expression. A new emotion ramps in over `onset` seconds while the old
one ramps out over `release`; neutral ramps every emotion out. The end key of a
ramp is written only once nothing can interrupt it (the next event, or time
passing it), because keys go into the track in time order.
"""

from __future__ import annotations

import logging
import math

from mimika.pipeline.api import EXPRESSIONS, FaceTrack, canonical_emotion, known_emotion_names

log = logging.getLogger(__name__)


class EmotionWriter:
    def __init__(self, track: FaceTrack, onset: float, release: float) -> None:
        self.track = track
        self.onset = onset
        self.release = release
        self._level = dict.fromkeys(EXPRESSIONS, 0.0)
        """Level of each channel at `_time` (the last key written or started)."""
        self._time = -math.inf
        self._ramps: dict[str, tuple[float, float, float, float]] = {}
        """channel -> (t0, v0, t1, v1): ramp whose start key is written and end key is not."""
        self._warned: set[str] = set()

    def set(self, time: float, name: str, intensity: float) -> None:
        """From `time` on, show `name` at `intensity` (0..1); "neutral" clears the face."""
        emotion = canonical_emotion(name)
        if emotion is None:
            if name not in self._warned:
                self._warned.add(name)
                log.warning(
                    "unknown emotion '%s' ignored (known: %s)", name, ", ".join(known_emotion_names())
                )
            return
        time = max(time, self._time, 0.0)
        self.flush(time)
        level = {c: self._value_at(c, time) for c in EXPRESSIONS}
        target = dict.fromkeys(EXPRESSIONS, 0.0)
        if emotion != "neutral":
            target[emotion] = min(1.0, max(0.0, float(intensity)))
        for channel in EXPRESSIONS:
            old, new = level[channel], target[channel]
            interrupted = self._ramps.pop(channel, None) is not None
            if interrupted or abs(new - old) >= 1e-9:
                self.track.add_key(channel, time, old)  # the ramp starts (or the old one ends) here
            self._level[channel] = old
            if abs(new - old) < 1e-9:
                continue
            duration = self.onset if new > old else self.release
            if duration <= 0:
                self.track.add_key(channel, time, new)
            else:
                self._ramps[channel] = (time, old, time + duration, new)
            self._level[channel] = new
        self._time = time

    def _value_at(self, channel: str, time: float) -> float:
        ramp = self._ramps.get(channel)
        if ramp is None:
            return self._level[channel]
        t0, v0, t1, v1 = ramp
        if time >= t1:
            return v1
        return v0 + (v1 - v0) * (time - t0) / (t1 - t0)

    def flush(self, until: float) -> None:
        """Write ramps up to `until`: the end key of those over, a key at `until` on the
        rest (so a live reader sees the ramp move). A later event starts no earlier."""
        for channel in list(self._ramps):
            t0, _v0, t1, v1 = self._ramps[channel]
            if t1 <= until:
                self.track.add_key(channel, t1, v1)
                del self._ramps[channel]
                self._time = max(self._time, t1)
            elif until > t0:
                value = self._value_at(channel, until)
                self.track.add_key(channel, until, value)
                self._ramps[channel] = (until, value, t1, v1)
                self._time = max(self._time, until)

    def level(self, channel: str) -> float:
        """The level `channel` is at or heading to."""
        return self._level[channel]
