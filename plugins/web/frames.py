"""The page's messages on the WebSocket: a frame's pose numbers (what an animator that is a
GpuFace computes: plugins/nurbs/gpu.py for the `nurbs` animator) and PCM audio.

For the `nurbs` animator the numbers are these:

The `nurbs` animator poses its skin nets as base + sum of target deltas times weights;
for the hand-built head a lip closure also scales the emotions down in the regions it
dominates, which is linear again once each emotion is split into the part outside those
regions and the part inside (two targets, coefficients w and w * (1 - closure)). The
fitted head's coefficients are its 53 ARKit weights. So a frame is: one coefficient per
exported target, then gaze (the eyes turn rigidly), jaw degrees, each eyelid's margin
angle, and the head's yaw, pitch and roll. The page does the rest. Everything
that is not linear (recipes, closures, clamps, lid angles) stays here, in the animator's
own code, so the page cannot drift from it.
"""

from __future__ import annotations

import struct

import numpy as np

FRAME_KIND = 1
AUDIO_KIND = 2


def frame_message(media_time: float, clock: float, values: np.ndarray) -> bytes:
    """Binary: kind 1, 3 pad bytes, uint32 count n, float64 media time, float64 server clock,
    then a bit per value (ceil(n / 8) bytes, little-endian bit order: set where the value is
    not zero) and the set values as float16 (a weight to 1/2048, an angle to 0.03 degrees):
    most of a fitted head's 53 ARKit weights are zero at any moment."""
    array = np.asarray(values, np.float32)
    nonzero = array != 0.0
    head = struct.pack("<B3xIdd", FRAME_KIND, len(array), media_time, clock)
    return head + np.packbits(nonzero, bitorder="little").tobytes() + array[nonzero].astype("<f2").tobytes()


def decode_frame(data: bytes) -> tuple[float, float, np.ndarray]:
    """(media time, server clock, float32 values) of a frame_message, as the page reads it."""
    kind, count, media_time, clock = struct.unpack_from("<B3xIdd", data)
    if kind != FRAME_KIND:
        raise ValueError(f"not a face frame (kind {kind})")
    mask_bytes = (count + 7) // 8
    mask = np.unpackbits(np.frombuffer(data, np.uint8, mask_bytes, 24), count=count, bitorder="little")
    values = np.zeros(count, np.float32)
    values[mask.astype(bool)] = np.frombuffer(data, "<f2", offset=24 + mask_bytes)
    return media_time, clock, values


def audio_message(start_sample: int, sample_rate: int, samples: np.ndarray) -> bytes:
    """Binary: kind 2, 3 pad bytes, uint32 sample rate, float64 first sample's index, then
    int16 PCM, mono."""
    pcm = np.clip(np.asarray(samples, np.float32) * 32767.0, -32768, 32767).astype("<i2")
    return struct.pack("<B3xId", AUDIO_KIND, sample_rate, float(start_sample)) + pcm.tobytes()
