"""Estimate audio/video sync of a rendered file from what it shows and sounds.

Decodes the video with PyAV, measures the mouth in every frame (mean darkness of a
mouth region: the open mouth shows the dark cavity) and the audio's RMS envelope,
and finds the offset that best aligns them by cross-correlation, to the millisecond.
The mouth region is found by itself (the window whose darkness follows the audio
best) unless --region is given.

    .venv/bin/python tools/av_sync.py hello.mp4
    .venv/bin/python tools/av_sync.py hello.mp4 --region 0.4,0.55,0.2,0.15

Positive offsets mean the picture lags the sound (sound leads); negative, the mouth
moves first. Exit status 1 if |offset| exceeds one frame.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import av
import numpy as np

DOWNSAMPLE = 4
MAX_LAG_S = 0.5


@dataclass(frozen=True)
class SyncResult:
    offset_ms: float
    """> 0: the picture lags the sound."""
    fps: float
    correlation: float
    region: tuple[int, int, int, int]
    """x, y, w, h in pixels of the mouth region used."""
    frames: int

    @property
    def offset_frames(self) -> float:
        return self.offset_ms * self.fps / 1000.0


def decode(path: Path) -> tuple[np.ndarray, float, np.ndarray, int]:
    """Luminance frames (n, h/4, w/4) float32, fps, mono audio float32, sample rate."""
    lumas, audio = [], []
    with av.open(str(path)) as container:
        if not container.streams.video or not container.streams.audio:
            raise SystemExit(f"{path}: needs both a video and an audio stream")
        video = container.streams.video[0]
        fps = float(video.average_rate or video.guessed_rate)
        rate = container.streams.audio[0].rate
        for frame in container.decode(video=0, audio=0):
            if isinstance(frame, av.VideoFrame):
                gray = frame.to_ndarray(format="gray").astype(np.float32)
                h, w = (gray.shape[0] // DOWNSAMPLE) * DOWNSAMPLE, (gray.shape[1] // DOWNSAMPLE) * DOWNSAMPLE
                small = (
                    gray[:h, :w]
                    .reshape(h // DOWNSAMPLE, DOWNSAMPLE, w // DOWNSAMPLE, DOWNSAMPLE)
                    .mean((1, 3))
                )
                lumas.append(small)
            else:
                samples = frame.to_ndarray().astype(np.float32)
                audio.append(
                    samples.mean(axis=0)
                    if samples.ndim == 2 and samples.shape[0] > 1
                    else samples.reshape(-1)
                )
    return np.stack(lumas), fps, np.concatenate(audio), rate


def envelope(audio: np.ndarray, rate: int, fps: float, frames: int, shift_s: float) -> np.ndarray:
    """RMS of the audio over one frame's span centred on each frame's time + shift_s."""
    cumsum = np.concatenate([[0.0], np.cumsum(audio.astype(np.float64) ** 2)])
    centres = np.arange(frames) / fps + shift_s
    lo = np.clip(np.round((centres - 0.5 / fps) * rate).astype(int), 0, len(audio))
    hi = np.clip(np.round((centres + 0.5 / fps) * rate).astype(int), 0, len(audio))
    width = np.maximum(hi - lo, 1)
    return np.sqrt((cumsum[hi] - cumsum[lo]) / width)


def _z(x: np.ndarray) -> np.ndarray:
    sd = x.std()
    return (x - x.mean()) / sd if sd > 1e-9 else np.zeros_like(x)


def correlation(mouth: np.ndarray, audio: np.ndarray, rate: int, fps: float, shift_s: float) -> float:
    return float(np.mean(_z(mouth) * _z(envelope(audio, rate, fps, len(mouth), shift_s))))


def region_signals(lumas: np.ndarray, size: int, stride: int) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Mean darkness (255 - luma) of every size x size window (downsampled pixels), per frame."""
    n, h, w = lumas.shape
    integral = np.zeros((n, h + 1, w + 1), dtype=np.float64)
    integral[:, 1:, 1:] = (255.0 - lumas).cumsum(1).cumsum(2)
    corners = [(y, x) for y in range(0, h - size + 1, stride) for x in range(0, w - size + 1, stride)]
    ys = np.array([c[0] for c in corners])
    xs = np.array([c[1] for c in corners])
    sums = (
        integral[:, ys + size, xs + size]
        - integral[:, ys, xs + size]
        - integral[:, ys + size, xs]
        + integral[:, ys, xs]
    )
    return sums / (size * size), corners


def measure(path: Path, region: tuple[float, float, float, float] | None = None) -> SyncResult:
    lumas, fps, audio, rate = decode(path)
    n, h, w = lumas.shape
    coarse = np.arange(-MAX_LAG_S, MAX_LAG_S + 1e-9, 1.0 / fps)
    if region is None:
        size = max(2, min(h, w) // 6)
        signals, corners = region_signals(lumas, size, max(1, size // 2))
        envelopes = np.stack([_z(envelope(audio, rate, fps, n, s)) for s in coarse])  # (lags, n)
        zs = np.stack([_z(s) for s in signals.T])  # (windows, n)
        scores = (zs @ envelopes.T / n).max(axis=1)
        best = int(np.argmax(scores))
        y, x = corners[best]
        box = (x, y, size, size)
    else:
        fx, fy, fw, fh = region
        box = (int(fx * w), int(fy * h), max(1, int(fw * w)), max(1, int(fh * h)))
    x, y, bw, bh = box
    mouth = (255.0 - lumas[:, y : y + bh, x : x + bw]).mean(axis=(1, 2))
    # coarse (one-frame steps), then to the millisecond around the best
    best_shift = max(coarse, key=lambda s: correlation(mouth, audio, rate, fps, s))
    fine = np.arange(best_shift - 1.0 / fps, best_shift + 1.0 / fps + 1e-9, 0.001)
    scores = np.array([correlation(mouth, audio, rate, fps, s) for s in fine])
    # the envelope at time t + shift matches the mouth at t: the sound comes `shift` after the picture
    shift = float(fine[int(np.argmax(scores))])
    return SyncResult(
        offset_ms=-shift * 1000.0,
        fps=fps,
        correlation=float(scores.max()),
        region=(x * DOWNSAMPLE, y * DOWNSAMPLE, bw * DOWNSAMPLE, bh * DOWNSAMPLE),
        frames=n,
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("video", type=Path)
    parser.add_argument("--region", help="mouth region x,y,w,h as fractions of the frame (default: found)")
    args = parser.parse_args(argv)
    if not args.video.is_file():
        print(f"av_sync: {args.video}: no such file", file=sys.stderr)
        return 2
    region = tuple(float(v) for v in args.region.split(",")) if args.region else None
    result = measure(args.video, region)
    x, y, w, h = result.region
    verdict = "within one frame" if abs(result.offset_frames) <= 1.0 else "MORE than one frame"
    lead = "picture lags sound" if result.offset_ms > 0 else "mouth moves first"
    print(
        f"{args.video}: {result.frames} frames at {result.fps:g} fps; mouth region x={x} y={y} {w}x{h} px; "
        f"offset {result.offset_ms:+.1f} ms = {result.offset_frames:+.2f} frames ({lead}); "
        f"correlation {result.correlation:.2f}; {verdict}"
    )
    return 0 if abs(result.offset_frames) <= 1.0 else 1


if __name__ == "__main__":
    sys.exit(main())
