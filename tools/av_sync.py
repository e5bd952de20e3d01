"""Estimate audio/video sync of a rendered file from what it shows and sounds.

Decodes the video with PyAV, measures the mouth in every frame (the area of dark
cavity in the mouth region, with levels set from that region over the whole clip)
and the audio's RMS envelope over each frame's span, and finds the offset that best
aligns them by cross-correlation, to the millisecond. The mouth region is found
from the picture alone (where it changes most) unless --region is given.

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

DOWNSAMPLE = 2
MAX_LAG_S = 0.5
CAVITY_PERCENTILE = 1.0
"""Of the mouth box's luminance over the clip: the cavity is open in some frames."""
MIN_CONTRAST = 8.0
"""Luma steps between the cavity's and the lips' levels below which there is no cavity."""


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


def decode(path: Path) -> tuple[np.ndarray, float, np.ndarray, int, float]:
    """Luminance frames (n, h/2, w/2) float32, fps, mono audio float32, sample rate, and
    how far the first audio sample's time is after the first frame's (from the timestamps)."""
    lumas, audio = [], []
    first_video = first_audio = None
    with av.open(str(path)) as container:
        if not container.streams.video or not container.streams.audio:
            raise SystemExit(f"{path}: needs both a video and an audio stream")
        video = container.streams.video[0]
        fps = float(video.average_rate or video.guessed_rate)
        rate = container.streams.audio[0].rate
        for frame in container.decode(video=0, audio=0):
            if isinstance(frame, av.VideoFrame):
                first_video = frame.time if first_video is None else first_video
                gray = frame.to_ndarray(format="gray").astype(np.float32)
                h, w = (gray.shape[0] // DOWNSAMPLE) * DOWNSAMPLE, (gray.shape[1] // DOWNSAMPLE) * DOWNSAMPLE
                small = (
                    gray[:h, :w]
                    .reshape(h // DOWNSAMPLE, DOWNSAMPLE, w // DOWNSAMPLE, DOWNSAMPLE)
                    .mean((1, 3))
                )
                lumas.append(small)
            else:
                first_audio = frame.time if first_audio is None else first_audio
                samples = frame.to_ndarray().astype(np.float32)
                audio.append(
                    samples.mean(axis=0)
                    if samples.ndim == 2 and samples.shape[0] > 1
                    else samples.reshape(-1)
                )
    return (
        np.stack(lumas),
        fps,
        np.concatenate(audio),
        rate,
        float((first_audio or 0.0) - (first_video or 0.0)),
    )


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


def _window_sums(image: np.ndarray, size: int) -> np.ndarray:
    """Sum of `image` over every size x size window (top-left corner indexing)."""
    integral = np.zeros((image.shape[0] + 1, image.shape[1] + 1))
    integral[1:, 1:] = image.cumsum(0).cumsum(1)
    return (
        integral[size:, size:] - integral[:-size, size:] - integral[size:, :-size] + integral[:-size, :-size]
    )


def find_mouth(lumas: np.ndarray) -> tuple[int, int, int, int]:
    """The window where the picture changes most: the mouth opening and closing over its
    dark cavity (a silhouette edge or a blink changes a thinner or paler area)."""
    _, h, w = lumas.shape
    size = max(3, min(h, w) // 12)
    sums = _window_sums(lumas.std(axis=0), size)
    y, x = (int(i) for i in np.unravel_index(int(np.argmax(sums)), sums.shape))
    # grow to twice the size around it, to hold the whole mouth
    x0, y0 = max(0, x - size // 2), max(0, y - size // 2)
    return x0, y0, min(w - x0, 2 * size), min(h - y0, 2 * size)


def mouth_signal(lumas: np.ndarray, box: tuple[int, int, int, int]) -> np.ndarray:
    """Per frame, the area of the box covered by the dark cavity, as a soft count.

    The levels come from the box's own luminance over the whole clip, not from fixed
    numbers: the cavity's shade is its 1st percentile, the lips' and skin's its median.
    A pixel counts fully at the cavity's shade or darker, not at all halfway to the
    median or lighter, and linearly between, so codec noise on a near-black cavity
    (video black decodes at 12-16) moves the count a little instead of flipping pixels
    in and out of a hard threshold. Mean darkness where the box has no darker part.
    """
    x, y, bw, bh = box
    region = lumas[:, y : y + bh, x : x + bw].astype(np.float64)
    cavity, body = np.percentile(region, [CAVITY_PERCENTILE, 50.0])
    top = cavity + 0.5 * (body - cavity)
    if top - cavity < MIN_CONTRAST:
        return 255.0 - region.mean(axis=(1, 2))
    weight = np.clip((top - region) / (top - cavity), 0.0, 1.0)
    return weight.sum(axis=(1, 2))


def measure(path: Path, region: tuple[float, float, float, float] | None = None) -> SyncResult:
    lumas, fps, audio, rate, audio_start = decode(path)
    if audio_start > 0:  # put the audio on the video's timeline: silence before it starts
        audio = np.concatenate([np.zeros(round(audio_start * rate), np.float32), audio])
    elif audio_start < 0:
        audio = audio[round(-audio_start * rate) :]
    n, h, w = lumas.shape
    if region is None:
        box = find_mouth(lumas)
    else:
        fx, fy, fw, fh = region
        box = (int(fx * w), int(fy * h), max(1, int(fw * w)), max(1, int(fh * h)))
    mouth = mouth_signal(lumas, box)
    # coarse (one-frame steps), then to the millisecond around the best
    coarse = np.arange(-MAX_LAG_S, MAX_LAG_S + 1e-9, 1.0 / fps)
    best_shift = max(coarse, key=lambda s: correlation(mouth, audio, rate, fps, s))
    fine = np.arange(best_shift - 1.0 / fps, best_shift + 1.0 / fps + 1e-9, 0.001)
    scores = np.array([correlation(mouth, audio, rate, fps, s) for s in fine])
    # the envelope at time t + shift matches the mouth at t: the sound comes `shift` after the picture
    shift = float(fine[int(np.argmax(scores))])
    x, y, bw, bh = box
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
