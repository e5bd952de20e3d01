"""Estimate audio/video sync of a rendered file from what it shows and sounds.

Decodes the video with PyAV, measures the mouth in every frame (the area of dark
cavity in the mouth region, with levels set from that region over the whole clip)
and the audio's RMS envelope over each frame's span, and finds the offset that best
aligns them: the envelope is correlated with the mouth over sliding windows (2 s,
every 0.5 s), for every offset within +-0.25 s to the millisecond, and the windows'
curves are averaged. One correlation over a whole clip can peak on a repeated
syllable rhythm or a weak stretch; windows that each agree on the offset cannot.
The confidence (0..1) is the least of: the windows' agreement (share within one frame
of the answer), how far the peak stands above the best rival one frame or more away,
and the peak's height; 0 for a peak at the end of the range. Below --min-confidence it is an error, not a guess.

    .venv/bin/python tools/av_sync.py hello.mp4
    .venv/bin/python tools/av_sync.py a.mp4 b.mp4 --region 0.4,0.55,0.2,0.15

Positive offsets mean the picture lags the sound (sound leads); negative, the mouth
moves first ("lead" is the opposite sign). Exit status 1 if |offset| exceeds one frame
(or --lead MIN,MAX is not met), 2 if a file cannot be measured with confidence.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import av
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from flood import flood

DOWNSAMPLE = 2
MAX_LAG_S = 0.25
"""Offsets searched: +-0.25 s. Farther, a syllable rhythm (4-6 a second) repeats the peak."""
STEP_S = 0.001
WINDOW_S = 2.0
HOP_S = 0.5
MIN_CONFIDENCE = 0.5
PEAK_FULL = 0.3
"""A windows-averaged peak correlation this high counts as fully confident."""
MARGIN_FULL = 0.15
"""A peak standing this far above its best rival counts as fully confident."""
MOUTH_SPREAD = 0.3
"""The mouth box covers the connected area changing at least this share of its peak."""
CAVITY_PERCENTILE = 1.0
"""Of the mouth box's luminance over the clip: the cavity is open in some frames."""
MIN_CONTRAST = 8.0
"""Luma steps between the cavity's and the lips' levels below which there is no cavity."""


class SyncError(Exception):
    """A clip whose offset cannot be told with confidence (or cannot be read)."""


@dataclass(frozen=True)
class SyncResult:
    offset_ms: float
    """> 0: the picture lags the sound."""
    fps: float
    correlation: float
    region: tuple[int, int, int, int]
    """x, y, w, h in pixels of the mouth region used."""
    frames: int
    confidence: float = 1.0
    """0..1: windows' agreement, peak margin and height, the least of them."""
    windows: int = 1

    @property
    def offset_frames(self) -> float:
        return self.offset_ms * self.fps / 1000.0

    @property
    def lead_ms(self) -> float:
        """> 0: the mouth moves before its sound."""
        return -self.offset_ms


def decode(path: Path) -> tuple[np.ndarray, float, np.ndarray, int, float]:
    """Luminance frames (n, h/2, w/2) float32, fps, mono audio float32, sample rate, and
    how far the first audio sample's time is after the first frame's (from the timestamps)."""
    lumas, audio = [], []
    first_video = first_audio = None
    with av.open(str(path)) as container:
        if not container.streams.video or not container.streams.audio:
            raise SyncError("needs both a video and an audio stream")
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


def envelopes(audio: np.ndarray, rate: int, fps: float, frames: int, shifts: np.ndarray) -> np.ndarray:
    """envelope() for every shift at once: (len(shifts), frames)."""
    cumsum = np.concatenate([[0.0], np.cumsum(audio.astype(np.float64) ** 2)])
    centres = np.arange(frames)[None, :] / fps + shifts[:, None]
    lo = np.clip(np.round((centres - 0.5 / fps) * rate).astype(int), 0, len(audio))
    hi = np.clip(np.round((centres + 0.5 / fps) * rate).astype(int), 0, len(audio))
    return np.sqrt((cumsum[hi] - cumsum[lo]) / np.maximum(hi - lo, 1))


def _z_rows(x: np.ndarray) -> np.ndarray:
    sd = x.std(axis=-1, keepdims=True)
    return np.divide(x - x.mean(axis=-1, keepdims=True), sd, out=np.zeros_like(x), where=sd > 1e-9)


def window_curves(signal: np.ndarray, env: np.ndarray, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Correlation against shift in each sliding window (n_windows, n_shifts), and each
    window's weight (the signal's spread there: a still stretch says nothing, weight 0)."""
    n = len(signal)
    size = max(4, round(WINDOW_S * fps))
    hop = max(1, round(HOP_S * fps))
    starts = list(range(0, max(1, n - size + 1), hop)) if n > size else [0]
    curves = np.zeros((len(starts), env.shape[0]))
    weights = np.zeros(len(starts))
    for i, s in enumerate(starts):
        m = signal[s : s + size]
        if m.std() > 1e-9:
            curves[i] = (_z_rows(env[:, s : s + size]) * _z_rows(m)[None, :]).mean(axis=1)
            weights[i] = 1.0
    return curves, weights


def motion_signal(lumas: np.ndarray, box: tuple[int, int, int, int]) -> np.ndarray:
    """Per pair of frames, how much the mouth box changes (mean absolute luma step)."""
    x, y, bw, bh = box
    region = lumas[:, y : y + bh, x : x + bw].astype(np.float64)
    return np.abs(np.diff(region, axis=0)).mean(axis=(1, 2))


OPENING = {
    "sil": 0.0, "PP": 0.0, "FF": 0.05, "TH": 0.16, "DD": 0.2, "kk": 0.26, "CH": 0.14, "SS": 0.06,
    "nn": 0.15, "RR": 0.14, "aa": 0.55, "E": 0.3, "ih": 0.2, "oh": 0.38, "ou": 0.12,
}  # fmt: skip
"""How open a mouth is for each viseme (the jaw of plugins/nurbs/recipes.yaml's shapes):
the phonemes of the audio predict the mouth's opening over time."""
PHONEME_WEIGHT = 2.0
"""The phoneme cue counts this many times a loudness cue: a closure or a rounded vowel is
told by what was said, which loudness cannot tell (rounded speech is loud and small)."""
HEARD_WEIGHT = 1.0
"""The weight of phones a recognizer heard (10 ms frames, boundaries a frame or two off)."""
SPREAD_S = 0.02
"""The predicted opening is smoothed over this much either side: the mouth moves between shapes."""

Timed = tuple[float, float, str]
"""(start s, end s, viseme) of one sound of the audio."""


def openings(phonemes: list[Timed], fps: float, frames: int, shifts: np.ndarray) -> np.ndarray:
    """The opening the phonemes predict about each frame's time + shift: (len(shifts), frames)."""
    step = 0.001
    end = frames / fps + float(np.abs(shifts).max()) + 1.0
    grid = np.zeros(int(end / step) + 1)
    for start, stop, viseme in phonemes:
        grid[max(0, round(start / step)) : max(0, round(stop / step))] = OPENING.get(viseme, 0.2)
    cumsum = np.concatenate([[0.0], np.cumsum(grid)])
    centres = np.arange(frames)[None, :] / fps + shifts[:, None]
    half = 0.5 / fps + SPREAD_S
    lo = np.clip(np.round((centres - half) / step).astype(int), 0, len(grid))
    hi = np.clip(np.round((centres + half) / step).astype(int), 0, len(grid))
    return (cumsum[hi] - cumsum[lo]) / np.maximum(hi - lo, 1)


def _cue(
    signal: np.ndarray, expected: np.ndarray, fps: float, n: int, weight: float
) -> tuple[np.ndarray, np.ndarray]:
    curves, weights = window_curves(signal[:n], expected[:, :n], fps)
    return curves, weights * weight


def best_offset(
    mouth: np.ndarray,
    audio: np.ndarray,
    rate: int,
    fps: float,
    motion: np.ndarray | None = None,
    phonemes: list[Timed] | None = None,
    phoneme_weight: float = PHONEME_WEIGHT,
) -> tuple[float, float, float, int]:
    """(shift s, peak correlation, confidence, windows): the envelope at t + shift matches
    the mouth at t, so the sound comes `shift` after the picture.

    Two cues, averaged window by window: the mouth's opening against loudness, and (with
    `motion`) how much the mouth moves between frames against how much the loudness
    changes. Opening alone misreads rounded speech ("Who knew the blue moon"), where
    the mouth is small while the sound is loud; movement sees the rounding come and go.
    With `phonemes` (the audio's own, known or heard), two more: the opening they predict
    against the mouth's, and its change against the mouth's movement, PHONEME_WEIGHT each."""
    shifts = np.arange(-MAX_LAG_S, MAX_LAG_S + 1e-9, STEP_S)
    env = envelopes(audio, rate, fps, len(mouth), shifts)
    n = len(mouth) if motion is None else min(len(motion), len(mouth) - 1)
    cues = [_cue(mouth, env, fps, n, 1.0)]
    if motion is not None:
        cues.append(_cue(motion, np.abs(np.diff(env, axis=1)), fps, n, 1.0))
    loud = len(cues)
    if phonemes:
        predicted = openings(phonemes, fps, len(mouth), shifts)
        cues.append(_cue(mouth, predicted, fps, n, phoneme_weight))
        if motion is not None:
            cues.append(_cue(motion, np.abs(np.diff(predicted, axis=1)), fps, n, phoneme_weight))
    curves, weights = _blend(cues)
    if weights.sum() <= 0:
        raise SyncError("the mouth never moves")
    mean = (curves * weights[:, None]).sum(axis=0) / weights.sum()
    best = int(np.argmax(mean))
    frame = 1.0 / fps
    agree = np.abs(shifts[np.argmax(curves, axis=1)] - shifts[best]) <= frame + 1e-9
    agreement = float(weights[agree].sum() / weights.sum())
    far = np.abs(shifts - shifts[best]) >= frame
    # the rival is the best local peak away from the answer (not the slope down from it)
    peaks = far & (mean >= np.roll(mean, 1)) & (mean >= np.roll(mean, -1))
    rival = float(mean[peaks].max()) if peaks.any() else float(mean[far].max(initial=-1.0))
    margin = float(mean[best]) - rival
    confidence = min(agreement, margin / MARGIN_FULL, float(mean[best]) / PEAK_FULL, 1.0)
    if best in (0, len(mean) - 1):  # still rising at the end of the range: the peak is beyond it
        confidence = 0.0
    loud_curves, loud_weights = _blend(cues[:loud])  # the correlation reported: loudness's
    peak = float((loud_curves[:, best] * loud_weights).sum() / max(loud_weights.sum(), 1e-12))
    return float(shifts[best]), peak, max(0.0, confidence), int((weights > 0).sum())


def _blend(cues: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """The cues' curves averaged window by window by their weights, and the windows' weights."""
    weights = sum(w for _, w in cues)
    curves = np.divide(
        sum(c * w[:, None] for c, w in cues),
        weights[:, None],
        out=np.zeros_like(cues[0][0]),
        where=weights[:, None] > 0,
    )
    return curves, weights


def _window_sums(image: np.ndarray, size: int) -> np.ndarray:
    """Sum of `image` over every size x size window (top-left corner indexing)."""
    integral = np.zeros((image.shape[0] + 1, image.shape[1] + 1))
    integral[1:, 1:] = image.cumsum(0).cumsum(1)
    return (
        integral[size:, size:] - integral[:-size, size:] - integral[size:, :-size] + integral[:-size, :-size]
    )


def find_mouth(lumas: np.ndarray) -> tuple[int, int, int, int]:
    """The window where the picture changes most (the mouth opening and closing over its
    dark cavity; a silhouette edge or a blink changes a thinner or paler area), grown over
    the connected area that changes at least MOUTH_SPREAD as much: a close-up's mouth is
    wider than any fixed window, and a small box sees only part of it."""
    _, h, w = lumas.shape
    size = max(3, min(h, w) // 12)
    spread = lumas.std(axis=0)
    sums = _window_sums(spread, size)
    y, x = (int(i) for i in np.unravel_index(int(np.argmax(sums)), sums.shape))
    # at least twice the window around it, to hold the whole mouth
    x0, y0 = max(0, x - size // 2), max(0, y - size // 2)
    x1, y1 = min(w, x0 + 2 * size), min(h, y0 + 2 * size)
    mask = spread >= MOUTH_SPREAD * spread[y : y + size, x : x + size].max()
    window = np.zeros_like(mask)
    window[y : y + size, x : x + size] = True
    grown = flood(mask, window)  # the changing area connected to the window
    ys, xs = np.nonzero(grown)
    if len(ys):
        x0, y0 = min(x0, int(xs.min())), min(y0, int(ys.min()))
        x1, y1 = max(x1, int(xs.max()) + 1), max(y1, int(ys.max()) + 1)
    return x0, y0, x1 - x0, y1 - y0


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


def load(path: Path) -> tuple[np.ndarray, float, np.ndarray, int]:
    """Luminance frames, fps, and the audio on the video's timeline (silence before it starts)."""
    try:
        lumas, fps, audio, rate, audio_start = decode(path)
    except (av.error.FFmpegError, ValueError) as exc:  # not a video, or one without frames
        raise SyncError(f"cannot read: {exc}") from None
    if audio_start > 0:
        audio = np.concatenate([np.zeros(round(audio_start * rate), np.float32), audio])
    elif audio_start < 0:
        audio = audio[round(-audio_start * rate) :]
    return lumas, fps, audio, rate


def mouth_box(
    lumas: np.ndarray, region: tuple[float, float, float, float] | None
) -> tuple[int, int, int, int]:
    _, h, w = lumas.shape
    if region is None:
        return find_mouth(lumas)
    fx, fy, fw, fh = region
    return (int(fx * w), int(fy * h), max(1, int(fw * w)), max(1, int(fh * h)))


def measure_signals(
    mouth: np.ndarray,
    audio: np.ndarray,
    rate: int,
    fps: float,
    min_confidence: float = MIN_CONFIDENCE,
    motion: np.ndarray | None = None,
    phonemes: list[Timed] | None = None,
    phoneme_weight: float = PHONEME_WEIGHT,
) -> tuple[float, float, float, int]:
    """(offset ms, correlation, confidence, windows) of a mouth signal against its audio
    (and the audio's phonemes, where known); SyncError when the confidence is below
    `min_confidence`."""
    shift, peak, confidence, windows = best_offset(mouth, audio, rate, fps, motion, phonemes, phoneme_weight)
    if confidence < min_confidence:
        raise SyncError(
            f"no reliable offset: confidence {confidence:.2f} < {min_confidence:.2f} "
            f"(best {-shift * 1000:+.0f} ms at correlation {peak:.2f} over {windows} windows)"
        )
    return -shift * 1000.0, peak, confidence, windows


def measure(
    path: Path,
    region: tuple[float, float, float, float] | None = None,
    min_confidence: float = MIN_CONFIDENCE,
    listen: bool = True,
) -> SyncResult:
    lumas, fps, audio, rate = load(path)
    box = mouth_box(lumas, region)
    mouth = mouth_signal(lumas, box)
    motion = motion_signal(lumas, box)
    phonemes = heard_phonemes(audio, rate) if listen else None
    offset_ms, peak, confidence, windows = measure_signals(
        mouth, audio, rate, fps, min_confidence, motion, phonemes, HEARD_WEIGHT
    )
    x, y, bw, bh = box
    return SyncResult(
        offset_ms=offset_ms,
        fps=fps,
        correlation=peak,
        region=(x * DOWNSAMPLE, y * DOWNSAMPLE, bw * DOWNSAMPLE, bh * DOWNSAMPLE),
        frames=len(mouth),
        confidence=confidence,
        windows=windows,
    )


def heard_phonemes(audio: np.ndarray, rate: int) -> list[Timed] | None:
    """The audio's phones as pocketsphinx hears them (Mimika's align plugin), as visemes;
    None where it is not installed or hears nothing."""
    try:
        from mimika.pipeline.visemes import phoneme_to_visemes
        from mimika.plugins.align.aligner import recognize_phones
        from mimika.plugins.align.decode import resample
    except ImportError:
        return None
    try:
        found = recognize_phones(resample(audio.astype(np.float32), rate, 16000), "en")
    except Exception:  # no recognizer here (its models missing): the loudness cues alone
        return None
    out = []
    for event in found.events:
        visemes = phoneme_to_visemes(event.symbol, event.alphabet) or ("sil",)
        out.append((event.start, event.end, visemes[0]))
    return out or None


def _pair(text: str | None, flag: str) -> tuple[float, float] | None:
    if text is None:
        return None
    try:
        low, high = (float(v) for v in text.split(","))
    except ValueError:
        raise SystemExit(f"av_sync: {flag} {text!r}: expected two numbers, MIN,MAX") from None
    return low, high


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("videos", type=Path, nargs="+")
    parser.add_argument("--region", help="mouth region x,y,w,h as fractions of the frame (default: found)")
    parser.add_argument("--min-confidence", type=float, default=MIN_CONFIDENCE)
    parser.add_argument("--lead", help="MIN,MAX ms the mouth must lead by (default: |offset| <= one frame)")
    args = parser.parse_args(argv)
    region = None
    if args.region:
        try:
            region = tuple(float(v) for v in args.region.split(","))
        except ValueError:
            region = ()
        if len(region) != 4:
            print(f"av_sync: --region {args.region!r}: expected four fractions x,y,w,h", file=sys.stderr)
            return 2
    lead = _pair(args.lead, "--lead")
    status, leads = 0, []
    for path in args.videos:
        if not path.is_file():
            print(f"av_sync: {path}: no such file", file=sys.stderr)
            status = 2
            continue
        try:
            result = measure(path, region, args.min_confidence)
        except SyncError as exc:
            print(f"av_sync: {path}: {exc}", file=sys.stderr)
            status = 2
            continue
        leads.append(result.lead_ms)
        ok = lead[0] <= result.lead_ms <= lead[1] if lead else abs(result.offset_frames) <= 1.0
        status = max(status, 0 if ok else 1)
        print(_line(path, result, ok, lead))
    if len(leads) > 1:
        print(f"overall: {len(leads)} clips, mouth leads by median {np.median(leads):+.1f} ms, "
              f"range {min(leads):+.1f} .. {max(leads):+.1f} ms")  # fmt: skip
    return status


def _line(path: Path, result: SyncResult, ok: bool, lead: tuple[float, float] | None) -> str:
    x, y, w, h = result.region
    if lead:
        verdict = f"lead {'within' if ok else 'OUTSIDE'} [{lead[0]:g}, {lead[1]:g}] ms"
    else:
        verdict = "within one frame" if ok else "MORE than one frame"
    side = "picture lags sound" if result.offset_ms > 0 else "mouth moves first"
    return (
        f"{path}: {result.frames} frames at {result.fps:g} fps; mouth region x={x} y={y} {w}x{h} px; "
        f"offset {result.offset_ms:+.1f} ms = {result.offset_frames:+.2f} frames ({side}); "
        f"correlation {result.correlation:.2f}; confidence {result.confidence:.2f} "
        f"over {result.windows} windows; {verdict}"
    )


if __name__ == "__main__":
    sys.exit(main())
