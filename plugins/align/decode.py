"""Any common recording (WAV of any rate, width or channels, float WAV, FLAC, MP3, Ogg) as mono
float32 samples, decoded and resampled by FFmpeg through PyAV, never by hand.

The length is checked against `max_media_seconds` from the container's header before any
sample is decoded, and again while decoding (a header may lie or say nothing), so an
oversized file is one line and no memory.
"""

from __future__ import annotations

from pathlib import Path

import av
import numpy as np

from mimika.pipeline.api import ENV_PREFIX, ConfigError, check_media_seconds, limit

SILENCE_PEAK = 10 ** (-50 / 20)
"""A recording whose loudest sample is below -50 dBFS holds no speech to align."""


def load_audio(path: Path, rate: int | None = None) -> tuple[np.ndarray, int]:
    """Mono float32 samples and their rate (the file's own, or `rate` when given)."""
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"{path}: audio file not found")
    if path.is_dir():
        raise ConfigError(f"{path}: is a folder, not an audio file")
    try:
        container = av.open(str(path), "r")
    except av.error.FFmpegError as exc:
        raise ConfigError(f"{path}: not an audio file FFmpeg can read ({_reason(exc)})") from None
    try:
        return _decode(container, path, rate)
    except av.error.FFmpegError as exc:
        raise ConfigError(f"{path}: cannot decode its audio ({_reason(exc)})") from None
    finally:
        container.close()


def _decode(container: av.container.InputContainer, path: Path, rate: int | None) -> tuple[np.ndarray, int]:
    if not container.streams.audio:
        raise ConfigError(f"{path}: holds no audio stream")
    stream = container.streams.audio[0]
    if container.duration is not None:
        check_media_seconds(container.duration / 1_000_000, str(path), "the recording")
    out_rate = int(rate or stream.rate or stream.codec_context.sample_rate or 0)
    if out_rate <= 0:
        raise ConfigError(f"{path}: the audio stream has no sample rate")
    # planar float in the file's own channel layout; the channels are averaged here, as
    # pipeline.audio does (FFmpeg's stereo-to-mono downmix adds them at -3 dB: +3 dB for speech)
    resampler = av.AudioResampler(format="fltp", rate=out_rate)
    cap = int(limit("max_media_seconds") * out_rate) + 1
    pieces: list[np.ndarray] = []
    count = 0
    for frame in container.decode(stream):
        frame.pts = None  # let the resampler number the output; some demuxers give gaps
        for piece in resampler.resample(frame):
            pieces.append(piece.to_ndarray().mean(axis=0))
            count += pieces[-1].size
        if count > cap:
            raise ConfigError(
                f"{path}: the recording is longer than the media limit of {limit('max_media_seconds'):g} s"
                f" (set {ENV_PREFIX}MAX_MEDIA_SECONDS to raise it)"
            )
    for piece in resampler.resample(None):
        pieces.append(piece.to_ndarray().mean(axis=0))
    samples = np.concatenate(pieces).astype(np.float32) if pieces else np.zeros(0, np.float32)
    np.nan_to_num(samples, copy=False, nan=0.0, posinf=1.0, neginf=-1.0)
    np.clip(samples, -1.0, 1.0, out=samples)
    return samples, out_rate


def resample(samples: np.ndarray, rate: int, to: int) -> np.ndarray:
    """`samples` (mono float32) at `to` Hz, through FFmpeg's resampler."""
    if rate == to or samples.size == 0:
        return samples.astype(np.float32, copy=False)
    frame = av.AudioFrame.from_ndarray(samples.astype(np.float32).reshape(1, -1), format="flt", layout="mono")
    frame.sample_rate = rate
    resampler = av.AudioResampler(format="flt", layout="mono", rate=to)
    pieces = [p.to_ndarray().reshape(-1) for p in resampler.resample(frame)]
    pieces += [p.to_ndarray().reshape(-1) for p in resampler.resample(None)]
    return np.concatenate(pieces).astype(np.float32) if pieces else np.zeros(0, np.float32)


def check_speech(samples: np.ndarray, rate: int, path: Path) -> None:
    """Refuse a recording that is empty or silence only: there is nothing to align it with."""
    if samples.size < rate // 10:
        raise ConfigError(f"{path}: the recording is {samples.size / rate:.3f} s long; nothing to align")
    peak = float(np.max(np.abs(samples)))
    if peak < SILENCE_PEAK:
        level = 20 * np.log10(peak) if peak > 0 else float("-inf")
        raise ConfigError(f"{path}: the recording is silence only (peak {level:.0f} dBFS, below -50 dBFS)")


def _reason(exc: Exception) -> str:
    return getattr(exc, "strerror", None) or str(exc).splitlines()[0][:120]
