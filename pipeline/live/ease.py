"""The face track drawn just after an interrupt: the old pose eases into the new track.

An interrupt swaps in a fresh mapper (neutral, idle life only); drawing its track at
once would make the face jump, so for `ease` seconds the animator is bound to this
blend of the two, with a smoothstep weight. An interrupt during an ease eases from this
blend, so eases chain; `settled()` drops the links already eased through, which keeps a
storm of interrupts from holding every old mapper's track, and any past MAX_LINKS (a
burst faster than the ease: the oldest blends jump to their end rather than each frame
sampling, recursively, hundreds of tracks).
"""

from __future__ import annotations

import numpy as np

from ..track import FaceTrack

MAX_LINKS = 16
"""Eases kept blending at once; a burst of interrupts beyond this cuts the oldest short."""


class EaseTrack(FaceTrack):
    """After an interrupt: the old track's pose eases into the new (neutral) track."""

    def __init__(self, old: FaceTrack, new: FaceTrack, start: float, ease: float) -> None:
        super().__init__(old.channels)
        self.old, self.new, self.t0, self.ease = old, new, start, max(ease, 1e-6)
        self._a = np.empty(len(old.channels))
        self._b = np.empty(len(old.channels))

    def weight(self, time: float) -> float:
        x = min(1.0, max(0.0, (time - self.t0) / self.ease))
        return x * x * (3 - 2 * x)

    def settled(self, time: float, depth: int = 1) -> FaceTrack:
        """This track as it is from `time` on: the new track once eased (or when `depth`
        links are already kept), else itself with the older eases it blends from cut the
        same way. Sampled forward only, so a dropped link is never needed again."""
        if self.weight(time) >= 1.0 or depth > MAX_LINKS:
            return self.new
        if isinstance(self.old, EaseTrack):
            self.old = self.old.settled(time, depth + 1)
        return self

    def sample(self, time: float, out: np.ndarray | None = None) -> np.ndarray:
        w = self.weight(time)
        if w >= 1.0:  # eased all the way: the old track no longer counts
            return self.new.sample(time, out)
        a = self.old.sample(time, self._a)
        b = self.new.sample(time, self._b)
        out = np.empty_like(a) if out is None else out
        np.subtract(b, a, out=out)
        out *= w
        out += a
        return out

    def value(self, channel: str, time: float) -> float:
        w = self.weight(time)
        if w >= 1.0:
            return self.new.value(channel, time)
        a, b = self.old.value(channel, time), self.new.value(channel, time)
        return a + (b - a) * w
