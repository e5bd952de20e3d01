"""The voice's level on the audio timeline, for a jaw that opens wider when the voice is loud.

Chunks arrive as the synthesizer makes them (live) or all at once (offline); either way
the energy is summed into fixed FRAME-second bins by absolute sample index, so the two
paths give the same levels. A level is the RMS over SMOOTH seconds centred on a time,
in dB below full scale; where no audio was heard it is unknown (NaN), and the jaw then
opens as its viseme alone says.
"""

from __future__ import annotations

import math

import numpy as np

from mimika.pipeline.api import AudioChunk

FRAME = 0.01
"""Seconds per energy bin."""
SMOOTH = 0.05
"""Seconds of audio a level averages: about a syllable's nucleus, shorter than a vowel."""
FLOOR_DB = -80.0
SILENCE_DB = -45.0
"""Audio no louder than this is a pause, not speech."""


class Loudness:
    """Energy bins of the heard audio, bounded: bins before `forget_before()` are dropped."""

    def __init__(self) -> None:
        self._rate = 0
        self._bin = 0
        """Samples per bin at the audio's rate."""
        self._first = 0
        """Index of the first bin held."""
        self._energy = np.zeros(0)
        self._count = np.zeros(0)

    def hear(self, chunk: AudioChunk) -> None:
        samples = np.asarray(chunk.samples, dtype=np.float64).reshape(-1)
        if not len(samples):
            return
        if chunk.sample_rate != self._rate:  # a new session rate: what was heard no longer lines up
            self._rate, self._bin = chunk.sample_rate, max(1, round(FRAME * chunk.sample_rate))
            self._first, self._energy, self._count = 0, np.zeros(0), np.zeros(0)
        index = (np.arange(len(samples)) + chunk.start_sample) // self._bin - self._first
        keep = index >= 0
        if not keep.any():
            return
        index, samples = index[keep], samples[keep]
        needed = int(index[-1]) + 1
        if needed > len(self._energy):
            self._energy = np.concatenate([self._energy, np.zeros(needed - len(self._energy))])
            self._count = np.concatenate([self._count, np.zeros(needed - len(self._count))])
        first = int(index[0])
        self._energy[first:needed] += np.bincount(index - first, weights=samples * samples)
        self._count[first:needed] += np.bincount(index - first)

    def forget_before(self, time: float) -> None:
        """Drop the bins wholly before `time` (s): nothing will ask for them again."""
        if not self._rate:
            return
        cut = math.floor((time - SMOOTH) / FRAME) - self._first
        if cut > 0:
            self._energy, self._count = self._energy[cut:], self._count[cut:]
            self._first += cut

    def quiet_before(self, time: float, drop_db: float, reach: float) -> float:
        """Seconds of quiet just before `time`: bins more than `drop_db` below the loudest of
        the `reach` seconds before it (a stop's closure before its release); 0 when all
        of it is silent (a pause, which says nothing of where a closure starts) or where the
        audio there was not heard."""
        if not self._rate:
            return 0.0
        end = math.floor(time / FRAME) - self._first
        start = max(end - round(reach / FRAME), 0)
        if end > len(self._energy) or end - start < 2:
            return 0.0
        counts = self._count[start:end]
        if (counts < 0.5 * self._bin).any():
            return 0.0
        level = 10.0 * np.log10(np.maximum(self._energy[start:end] / counts, 1e-12))
        if level.max() < SILENCE_DB:
            return 0.0
        loud = np.nonzero(level >= level.max() - drop_db)[0]
        return (end - start - 1 - int(loud[-1])) * FRAME

    def levels_db(self, times: np.ndarray) -> np.ndarray:
        """dBFS of the audio around each time; NaN where none of it was heard."""
        out = np.full(len(times), np.nan)
        if not self._rate or not len(self._energy):
            return out
        energy = np.concatenate([[0.0], np.cumsum(self._energy)])
        count = np.concatenate([[0.0], np.cumsum(self._count)])
        half = 0.5 * SMOOTH / FRAME
        lo = np.clip(np.round(times / FRAME - half).astype(int) - self._first, 0, len(self._energy))
        hi = np.clip(np.round(times / FRAME + half).astype(int) - self._first, 0, len(self._energy))
        heard = count[hi] - count[lo]
        full = heard >= 0.5 * SMOOTH * self._rate
        mean = np.divide(energy[hi] - energy[lo], heard, out=np.zeros(len(times)), where=heard > 0)
        out[full] = np.maximum(10.0 * np.log10(np.maximum(mean[full], 1e-12)), FLOOR_DB)
        return out
