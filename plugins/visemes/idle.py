"""Idle life: blinks, gaze shifts, head sway and nods, breathing; quieter while speaking.

Every component draws from its own seeded random stream, so turning one off leaves
the others as they were, and the same seed and events give the same track. Keys
come from `advance(until)`: blinks and gaze shifts as whole events, sway and breath
on a fixed 10 Hz grid of absolute times (the same keys however often it is called).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mimika.pipeline.api import FaceTrack

GRID = 0.1
"""Step of the smooth channels (head, breath): slow enough that linear keys look smooth."""
GAZE_MOVE = 0.05
"""A saccade takes about 50 ms."""
NOD_LENGTH = 0.5


@dataclass(frozen=True)
class IdleSettings:
    blink: bool = True
    blink_interval: tuple[float, float] = (2.0, 6.0)
    blink_duration: float = 0.15
    gaze: bool = True
    head_motion: bool = True
    breathing: bool = True
    amplitude: float = 1.0
    speaking_damping: float = 0.5
    """While speaking, gaze wander and head sway shrink by this share (nods are added)."""


class IdleLife:
    def __init__(
        self, track: FaceTrack, settings: IdleSettings, seed: int, speaking: Callable[[float], float]
    ) -> None:
        self.track = track
        self.s = settings
        self.speaking = speaking
        rng = {
            name: np.random.default_rng([seed, k])
            for k, name in enumerate(("blink", "gaze", "head", "nod", "breath"))
        }
        self._rng = rng
        lo, hi = settings.blink_interval
        self._next_blink = float(rng["blink"].uniform(0.5 * lo, hi))
        self._next_gaze = float(rng["gaze"].uniform(0.5, 2.0))
        self._gaze = (0.0, 0.0)
        # head sway: three incommensurate sines per axis, random phases
        head = rng["head"]
        self._sway = {
            axis: (head.uniform(0.07, 0.35, 3), head.uniform(0, 2 * math.pi, 3), amp)
            for axis, amp in (("head_yaw", 0.035), ("head_pitch", 0.02), ("head_roll", 0.015))
        }
        self._nods: list[float] = []
        self._next_nod = float(rng["nod"].uniform(1.0, 4.0))
        self._breath_phase = float(rng["breath"].uniform(0, 1))
        self._grid_next = 0  # index of the next grid key
        self._until = 0.0

    def _damp(self, time: float) -> float:
        return self.s.amplitude * (1.0 - self.s.speaking_damping * self.speaking(time))

    def advance(self, until: float) -> None:
        if until <= self._until:
            return
        self._skip_forgotten()
        if self.s.blink:
            self._blinks(until)
        if self.s.gaze:
            self._gazes(until)
        if self.s.head_motion or self.s.breathing:
            self._grid(until)
        self._until = until

    def _skip_forgotten(self) -> None:
        """A track that forgets before F (a fresh one after an interrupt) is never drawn
        before F: start life there, each next event kept as far after F as it was after
        the last advance, rather than writing keys from 0 that are dropped at once."""
        gap = self.track.forgotten - self._until
        if gap <= 0:
            return
        self._next_blink += gap
        self._next_gaze += gap
        self._next_nod += gap
        self._grid_next = max(self._grid_next, math.ceil(self.track.forgotten / GRID - 1e-9))
        self._until = self.track.forgotten

    def _blinks(self, until: float) -> None:
        lo, hi = self.s.blink_interval
        d = self.s.blink_duration
        rng = self._rng["blink"]
        while self._next_blink <= until:
            t = self._next_blink
            self.track.add_keys("blink", (t, t + 0.35 * d, t + 0.5 * d, t + d), (0.0, 1.0, 1.0, 0.0))
            gap = 0.25 if rng.random() < 0.1 else float(rng.uniform(lo, hi))  # now and then a double blink
            self._next_blink = t + d + gap

    def _gazes(self, until: float) -> None:
        rng = self._rng["gaze"]
        while self._next_gaze <= until:
            t = self._next_gaze
            if rng.random() < 0.4:
                target = (0.0, 0.0)  # back to the listener
            else:
                k = self._damp(t)
                target = (float(rng.normal(0, 0.08)) * k, float(rng.normal(0, 0.04)) * k)
            for channel, old, new in zip(("gaze_x", "gaze_y"), self._gaze, target, strict=True):
                self.track.add_keys(channel, (t, t + GAZE_MOVE), (old, new))
            self._gaze = target
            self._next_gaze = t + GAZE_MOVE + float(rng.uniform(0.8, 3.5))

    def _nod_offset(self, time: float) -> float:
        offset = 0.0
        for start in self._nods:
            x = (time - start) / NOD_LENGTH
            if 0.0 <= x <= 1.0:
                offset += 0.5 - 0.5 * math.cos(2 * math.pi * x)
        return 0.04 * self.s.amplitude * offset

    def _grid(self, until: float) -> None:
        rng = self._rng["nod"]
        while self._next_nod <= until:
            if self.speaking(self._next_nod) > 0.5:
                self._nods.append(self._next_nod)
            self._next_nod += float(rng.uniform(2.5, 6.0))
        last = math.floor(until / GRID + 1e-9)
        for i in range(self._grid_next, last + 1):
            t = i * GRID
            if self.s.head_motion:
                k = self._damp(t)
                for axis, (freq, phase, amp) in self._sway.items():
                    value = amp * k * float(np.sin(2 * math.pi * freq * t + phase).sum()) / 3.0
                    if axis == "head_pitch":
                        value += self._nod_offset(t)
                    self.track.add_key(axis, t, value)
            if self.s.breathing:
                talking = self.speaking(t)
                period = 4.0 + 1.0 * talking
                self._breath_phase = (self._breath_phase + GRID / period) % 1.0
                depth = self.s.amplitude * (1.0 - 0.7 * talking)
                self.track.add_key(
                    "breath", t, depth * (0.5 - 0.5 * math.cos(2 * math.pi * self._breath_phase))
                )
        self._grid_next = last + 1
        self._nods = [n for n in self._nods if n + NOD_LENGTH >= until - 1.0]
