"""WAV files as Mimika keeps them: mono 16-bit PCM, which is exact for every
synthesizer we drive (they all produce 16-bit samples), so a replay is bit-identical."""

from __future__ import annotations

import wave
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from .errors import ConfigError
from .events import AudioChunk
from .files import atomic_output


def to_int16(samples: np.ndarray) -> np.ndarray:
    return np.clip(np.round(samples * 32768.0), -32768, 32767).astype("<i2")


def write_wav(path: Path, chunks: Iterable[AudioChunk] | np.ndarray, sample_rate: int) -> None:
    """Write atomically: a failed write never leaves a half file under `path`."""
    path = Path(path)
    samples = chunks if isinstance(chunks, np.ndarray) else concat_chunks(list(chunks))
    with atomic_output(path) as tmp, wave.open(str(tmp), "wb") as out:
        out.setnchannels(1)
        out.setsampwidth(2)
        out.setframerate(sample_rate)
        out.writeframes(to_int16(samples).tobytes())


def read_wav(path: Path) -> tuple[np.ndarray, int]:
    """Mono float32 samples and the rate; stereo is mixed down, 8/16/32-bit PCM accepted."""
    try:
        with wave.open(str(path), "rb") as src:
            width, channels, rate = src.getsampwidth(), src.getnchannels(), src.getframerate()
            raw = src.readframes(src.getnframes())
    except FileNotFoundError:
        raise ConfigError(f"{path}: audio file not found") from None
    except (wave.Error, EOFError) as exc:
        raise ConfigError(f"{path}: not a PCM WAV file ({exc})") from None
    if width == 1:
        data = (np.frombuffer(raw, np.uint8).astype(np.float32) - 128.0) / 128.0
    elif width == 2:
        data = np.frombuffer(raw, "<i2").astype(np.float32) / 32768.0
    elif width == 4:
        data = np.frombuffer(raw, "<i4").astype(np.float32) / 2147483648.0
    else:
        raise ConfigError(f"{path}: {8 * width}-bit WAV is not supported (use 8, 16 or 32-bit PCM)")
    if channels > 1:
        data = data.reshape(-1, channels).mean(axis=1, dtype=np.float32)
    return data.astype(np.float32, copy=False), rate


def concat_chunks(chunks: list[AudioChunk]) -> np.ndarray:
    """Place chunks at their start samples; gaps become silence."""
    if not chunks:
        return np.zeros(0, np.float32)
    end = max(c.end_sample for c in chunks)
    out = np.zeros(end, np.float32)
    for chunk in chunks:
        out[chunk.start_sample : chunk.end_sample] = chunk.samples
    return out
