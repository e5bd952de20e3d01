"""FaceTrack: the weight curves that say how much of each channel the face shows.

Each channel is a piecewise-linear curve of keys appended in time order, so the
mapper can keep adding keys while the animator samples (live playback). Sampling
walks a per-channel cursor, so a frame costs O(channels) however long the session;
`forget_before` drops keys in the past, which keeps memory bounded for hours.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Iterable, Sequence

import numpy as np


class _Curve:
    __slots__ = ("base", "cursor", "times", "values")

    def __init__(self) -> None:
        self.times: list[float] = []
        self.values: list[float] = []
        self.cursor = 0
        self.base = 0.0
        """Value before the first key (and after all keys are forgotten)."""

    def add(self, time: float, value: float) -> None:
        if self.times and time < self.times[-1]:
            raise ValueError(f"key at {time:.6f}s is before the last key at {self.times[-1]:.6f}s")
        self.times.append(time)
        self.values.append(value)

    def sample(self, time: float) -> float:
        times = self.times
        if not times:
            return self.base
        if time <= times[0]:
            self.cursor = 0
            return self.values[0] if time == times[0] else self.base
        if time >= times[-1]:
            self.cursor = len(times) - 1
            return self.values[-1]
        i = min(self.cursor, len(times) - 2)
        if times[i] > time:  # sampled backwards: restart the walk from the start
            i = 0
        while times[i + 1] <= time:
            i += 1
        self.cursor = i
        t0, t1 = times[i], times[i + 1]
        v0, v1 = self.values[i], self.values[i + 1]
        return v0 + (v1 - v0) * (time - t0) / (t1 - t0) if t1 > t0 else v1

    def forget_before(self, time: float) -> None:
        """Drop keys wholly before `time`, keeping the one that still shapes it."""
        keep_from = 0
        while keep_from + 1 < len(self.times) and self.times[keep_from + 1] <= time:
            keep_from += 1
        if keep_from:
            del self.times[:keep_from]
            del self.values[:keep_from]
            self.cursor = max(0, self.cursor - keep_from)


class FaceTrack:
    """Named channels (visemes, emotions, idle) sampled at any media time."""

    def __init__(self, channels: Sequence[str], defaults: dict[str, float] | None = None) -> None:
        if len(set(channels)) != len(channels):
            raise ValueError("channel names must be unique")
        self.channels: tuple[str, ...] = tuple(channels)
        self.index: dict[str, int] = {name: i for i, name in enumerate(self.channels)}
        self._curves = [_Curve() for _ in self.channels]
        for name, value in (defaults or {}).items():
            self._curves[self.index[name]].base = value
        self._lock = threading.Lock()
        self.end_time = 0.0
        """The latest time any key was added at: the track is known up to here."""
        self.finished = False
        """Set by the mapper when no more keys will come for the current utterance."""
        self.forgotten = -math.inf
        """forget_before()'s latest time: nothing before it is sampled any more, so writers
        (idle life, the viseme stream) skip keys for those times instead of computing them."""

    def add_key(self, channel: str, time: float, value: float) -> None:
        with self._lock:
            self._curves[self.index[channel]].add(float(time), float(value))
            self.end_time = max(self.end_time, float(time))

    def add_keys(self, channel: str, times: Iterable[float], values: Iterable[float]) -> None:
        with self._lock:
            curve = self._curves[self.index[channel]]
            for time, value in zip(times, values, strict=True):
                curve.add(float(time), float(value))
                self.end_time = max(self.end_time, float(time))

    def sample(self, time: float, out: np.ndarray | None = None) -> np.ndarray:
        """All channel values at `time`, in `channels` order (written into `out` if given)."""
        if out is None:
            out = np.empty(len(self._curves), dtype=np.float64)
        with self._lock:
            for i, curve in enumerate(self._curves):
                out[i] = curve.sample(time)
        return out

    def sample_dict(self, time: float) -> dict[str, float]:
        return dict(zip(self.channels, self.sample(time).tolist(), strict=True))

    def value(self, channel: str, time: float) -> float:
        with self._lock:
            return self._curves[self.index[channel]].sample(time)

    def forget_before(self, time: float) -> None:
        """Drop keys only times before `time` need; the track is not sampled before it again
        (a fresh track made at `time` is told so this way, and writes nothing earlier)."""
        with self._lock:
            self.forgotten = max(self.forgotten, float(time))
            for curve in self._curves:
                curve.forget_before(time)

    def key_count(self) -> int:
        with self._lock:
            return sum(len(curve.times) for curve in self._curves)
