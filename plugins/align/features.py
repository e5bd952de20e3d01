"""MFCCs in numpy: the spectral envelope that two voices saying the same words share.

Both recordings are brought to `RATE` first, so one filterbank serves both. Each
coefficient is normalized over the utterance (mean and variance), which removes most
of what differs between a synthetic and a human voice: the channel, the loudness and
part of the speaker.
"""

from __future__ import annotations

from functools import cache

import numpy as np

RATE = 16000
HOP = 80
"""5 ms: phoneme boundaries are wanted to a few ms, and DTW's cost grows with frames squared."""
WINDOW = 400
"""25 ms Hamming window, the usual speech analysis frame."""
FFT = 400
"""The window itself: pocketfft does 400 points faster than 512, and no zero padding is needed."""
MELS = 26
COEFFS = 10
"""c1-c9 kept: the envelope's broad shape, what a synthetic and a human voice share; the higher
cepstra follow the speaker and the pitch (13 gave 34 ms median word error on the human clips,
10 gave 27 ms; espeak speech the same either way)."""
LOW_HZ, HIGH_HZ = 100.0, 3800.0
"""Telephone band: the features then mean the same for a wide-band and a telephone recording."""


def frame_seconds() -> float:
    return HOP / RATE


def frames(samples: np.ndarray) -> np.ndarray:
    """(n, WINDOW) windows, frame k centred on sample (k + 0.5) * HOP."""
    pad = WINDOW // 2 - HOP // 2
    x = np.pad(samples.astype(np.float32), (pad, WINDOW))
    count = max(1, int(np.ceil(samples.size / HOP)))
    view = np.lib.stride_tricks.sliding_window_view(x, WINDOW)[::HOP][:count]
    return view * _window()


def log_mel_of(windows: np.ndarray) -> np.ndarray:
    """(n, MELS) log mel energies of windowed frames."""
    spectrum = np.abs(np.fft.rfft(windows, FFT)) ** 2
    return np.log(spectrum @ _filterbank().T + 1e-8)


ENERGY_WEIGHT = 4.0
"""Weight of the normalized log energy beside the cepstra: it tells speech from pauses, which
the cepstra alone (loudness removed) confuse in a noisy human recording."""
ENERGY_FLOOR_DB = 50.0
SPEECH_BELOW_PEAK_DB = 35.0
DITHER = 10 ** (-70 / 20)


def analyze(samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The features (see `mfcc`) and a boolean per frame, speech: louder than the utterance's
    peak (99th percentile) less SPEECH_BELOW_PEAK_DB. The frames are cut once for both."""
    x = samples + np.random.default_rng(0).normal(0, DITHER, samples.size).astype(np.float32)
    windows = frames(x)
    ceps = (log_mel_of(windows) @ _dct().T)[:, 1:]
    db = 10 * np.log10(np.mean(windows**2, axis=1) + 1e-12)
    peak = np.percentile(db, 99)
    speech = db > peak - SPEECH_BELOW_PEAK_DB
    floored = np.maximum(db, peak - ENERGY_FLOOR_DB)[:, None]
    feats = normalize(np.hstack([ceps, delta(ceps), floored]))
    feats[:, -1] *= ENERGY_WEIGHT
    return feats, speech


def mfcc(samples: np.ndarray) -> np.ndarray:
    """(n, 2 * (COEFFS - 1) + 1): normalized cepstra without c0, their deltas, and log energy
    (floored ENERGY_FLOOR_DB below the peak). A fixed, seeded dither keeps digital silence
    from being -inf dB."""
    return analyze(samples)[0]


def delta(feats: np.ndarray, width: int = 2) -> np.ndarray:
    padded = np.pad(feats, ((width, width), (0, 0)), mode="edge")
    n = len(feats)
    out = np.zeros_like(feats)
    for k in range(1, width + 1):
        out += k * (padded[width + k : width + k + n] - padded[width - k : width - k + n])
    return out / (2 * sum(k * k for k in range(1, width + 1)))


def normalize(feats: np.ndarray) -> np.ndarray:
    std = feats.std(axis=0)
    return ((feats - feats.mean(axis=0)) / np.where(std > 1e-6, std, 1.0)).astype(np.float32)


@cache
def _window() -> np.ndarray:
    return np.hamming(WINDOW).astype(np.float32)


@cache
def _filterbank() -> np.ndarray:
    def mel(hz: np.ndarray | float) -> np.ndarray:
        return 2595 * np.log10(1 + np.asarray(hz) / 700)

    points = 700 * (10 ** (np.linspace(mel(LOW_HZ), mel(HIGH_HZ), MELS + 2) / 2595) - 1)
    bins = np.fft.rfftfreq(FFT, 1 / RATE)
    bank = np.zeros((MELS, bins.size), np.float32)
    for m in range(MELS):
        lo, mid, hi = points[m : m + 3]
        rise = (bins - lo) / (mid - lo)
        fall = (hi - bins) / (hi - mid)
        bank[m] = np.clip(np.minimum(rise, fall), 0, None)
    return bank


@cache
def _dct() -> np.ndarray:
    n = np.arange(MELS)
    k = np.arange(COEFFS)[:, None]
    return (np.cos(np.pi * k * (2 * n + 1) / (2 * MELS)) * np.sqrt(2 / MELS)).astype(np.float32)
