"""WAV files as Mimika keeps them: mono 16-bit PCM, which is exact for every
synthesizer we drive (they all produce 16-bit samples), so a replay is bit-identical."""

from __future__ import annotations

import os
import struct
import wave
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import numpy as np

from .errors import ConfigError
from .events import AudioChunk
from .files import atomic_output, file_kind
from .limits import check_media_seconds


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


FORMAT_PCM = 0x0001
FORMAT_FLOAT = 0x0003
FORMAT_EXTENSIBLE = 0xFFFE
GUID_TAIL = b"\x00\x00\x00\x00\x10\x00\x80\x00\x00\xaa\x00\x38\x9b\x71"
"""KSDATAFORMAT_SUBTYPE_* GUIDs are the format tag followed by these 14 bytes."""
MIN_RATE, MAX_RATE = 1000, 384000
"""The rates a WAV may have: below 1 kHz is no speech, and the encoders refuse it (late)."""
MAX_CHANNELS = 64
MAX_CHUNKS = 1000
"""Chunks a WAV may have before its samples (a file of empty chunks would be read 8 bytes at a time)."""
BLOCK_FRAMES = 1 << 20
"""Frames decoded at a time, so downmixing a many-channel file needs one block, not all of it."""


@dataclass(frozen=True)
class WavInfo:
    """What a WAV's header says, checked: where its samples are and how to read them."""

    rate: int
    channels: int
    bits: int
    floating: bool
    frames: int
    data_offset: int

    @property
    def frame_bytes(self) -> int:
        return self.channels * self.bits // 8

    @property
    def seconds(self) -> float:
        return self.frames / self.rate


def wav_info(path: Path) -> WavInfo:
    """Parse and check a WAV's header (PCM 8/16/24/32-bit, float 32/64-bit, plain or
    WAVE_FORMAT_EXTENSIBLE, any channel count up to 64) without reading its samples."""
    path = Path(path)
    kind = file_kind(path)
    if kind not in (None, "missing", "a regular file"):  # open() waits for ever on a FIFO
        raise ConfigError(f"{path}: is {kind}, not a WAV file")
    try:
        with open(path, "rb") as src:
            return _parse_header(src, path, os.fstat(src.fileno()).st_size)
    except FileNotFoundError:
        raise ConfigError(f"{path}: audio file not found") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror or exc})") from None


def _parse_header(src: BinaryIO, path: Path, size: int) -> WavInfo:
    head = src.read(12)
    if head[:4] == b"RF64":
        raise ConfigError(f"{path}: an RF64 WAV (over 4 GB) is not supported")
    if len(head) < 12 or head[:4] != b"RIFF" or head[8:12] != b"WAVE":
        raise ConfigError(f"{path}: not a WAV file (expected a RIFF/WAVE header)")
    fmt: bytes | None = None
    for _ in range(MAX_CHUNKS):
        chunk = src.read(8)
        if len(chunk) < 8:
            raise ConfigError(f"{path}: not a usable WAV file (no {'data' if fmt else 'fmt'} chunk)")
        name, length = chunk[:4], struct.unpack("<I", chunk[4:])[0]
        if name == b"fmt ":
            if not 16 <= length <= 1024:
                raise ConfigError(f"{path}: not a usable WAV file (a fmt chunk of {length} bytes)")
            fmt = src.read(length)
            if len(fmt) < length:
                raise ConfigError(f"{path}: not a usable WAV file (the fmt chunk is cut short)")
            src.seek(length & 1, 1)
        elif name == b"data":
            if fmt is None:
                raise ConfigError(f"{path}: not a usable WAV file (data before the fmt chunk)")
            offset = src.tell()
            available = max(0, min(length, size - offset))  # a streamed WAV says 0xFFFFFFFF
            return _format(fmt, path, available, offset)
        else:
            src.seek(length + (length & 1), 1)
    raise ConfigError(f"{path}: not a usable WAV file (more than {MAX_CHUNKS} chunks before the samples)")


def _format(fmt: bytes, path: Path, data_bytes: int, offset: int) -> WavInfo:
    tag, channels, rate, _byte_rate, _align, bits = struct.unpack("<HHIIHH", fmt[:16])
    if tag == FORMAT_EXTENSIBLE:
        if len(fmt) < 40 or fmt[26:40] != GUID_TAIL:
            raise ConfigError(f"{path}: WAVE_FORMAT_EXTENSIBLE with an unknown sub-format is not supported")
        tag = struct.unpack("<H", fmt[24:26])[0]
    if tag not in (FORMAT_PCM, FORMAT_FLOAT):
        raise ConfigError(f"{path}: WAV format tag {tag:#06x} is not supported (use PCM or 32-bit float)")
    floating = tag == FORMAT_FLOAT
    if (floating and bits not in (32, 64)) or (not floating and bits not in (8, 16, 24, 32)):
        kind = "float" if floating else "PCM"
        raise ConfigError(
            f"{path}: {bits}-bit {kind} WAV is not supported (use 8, 16, 24 or 32-bit PCM, or float)"
        )
    if not 1 <= channels <= MAX_CHANNELS:
        raise ConfigError(f"{path}: a WAV with {channels} channels is not supported (1 to {MAX_CHANNELS})")
    if not MIN_RATE <= rate <= MAX_RATE:
        raise ConfigError(f"{path}: sample rate {rate} Hz is outside {MIN_RATE}-{MAX_RATE} Hz")
    frames = data_bytes // (channels * bits // 8)
    info = WavInfo(rate, channels, bits, floating, frames, offset)
    check_media_seconds(info.seconds, str(path), "the WAV")
    return info


def read_wav(path: Path) -> tuple[np.ndarray, int]:
    """Mono float32 samples in [-1, 1] and the rate; channels are averaged. The header is
    checked (rate, format, length against the limits) before any sample is read."""
    path = Path(path)
    info = wav_info(path)
    out = np.empty(info.frames, np.float32)
    try:
        with open(path, "rb") as src:
            src.seek(info.data_offset)
            for first in range(0, info.frames, BLOCK_FRAMES):
                count = min(BLOCK_FRAMES, info.frames - first)
                raw = src.read(count * info.frame_bytes)
                if len(raw) < count * info.frame_bytes:
                    raise ConfigError(f"{path}: the WAV's samples are cut short (changed while read?)")
                out[first : first + count] = _mono(_decode(raw, info), info.channels)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror or exc})") from None
    return out, info.rate


def _decode(raw: bytes, info: WavInfo) -> np.ndarray:
    """Interleaved samples as float32 in [-1, 1] (float input clipped, NaN made silence)."""
    if info.floating:
        data = np.frombuffer(raw, "<f4" if info.bits == 32 else "<f8")
        # Clipped before the cast: a float64 sample of 1e300 overflows float32 (and numpy warns).
        data = np.clip(np.nan_to_num(data, nan=0.0, posinf=1.0, neginf=-1.0), -1.0, 1.0)
        return data.astype(np.float32)
    if info.bits == 8:
        return (np.frombuffer(raw, np.uint8).astype(np.float32) - 128.0) / 128.0
    if info.bits == 16:
        return np.frombuffer(raw, "<i2").astype(np.float32) / 32768.0
    if info.bits == 24:
        b = np.frombuffer(raw, np.uint8).reshape(-1, 3).astype(np.int32)
        value = b[:, 0] | (b[:, 1] << 8) | (b[:, 2] << 16)
        return ((value ^ 0x800000) - 0x800000).astype(np.float32) / 8388608.0
    return (np.frombuffer(raw, "<i4").astype(np.float64) / 2147483648.0).astype(np.float32)


def _mono(data: np.ndarray, channels: int) -> np.ndarray:
    if channels == 1:
        return data
    return data.reshape(-1, channels).mean(axis=1, dtype=np.float32)


def concat_chunks(chunks: list[AudioChunk]) -> np.ndarray:
    """Place chunks at their start samples; gaps become silence."""
    if not chunks:
        return np.zeros(0, np.float32)
    end = max(c.end_sample for c in chunks)
    out = np.zeros(end, np.float32)
    for chunk in chunks:
        out[chunk.start_sample : chunk.end_sample] = chunk.samples
    return out
