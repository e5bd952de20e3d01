"""A frame for the page: the animator's channel weights as a few dozen numbers that pose linearly.

The `nurbs` animator poses its skin nets as base + sum of target deltas times weights;
for the hand-built head a lip closure also scales the emotions down in the regions it
dominates, which is linear again once each emotion is split into the part outside those
regions and the part inside (two targets, coefficients w and w * (1 - closure)). The
fitted head's coefficients are its 53 ARKit weights. So a frame is: one coefficient per
exported target, then gaze (the eyes turn rigidly), jaw degrees, each eyelid's margin
angle, and the head's yaw, pitch and roll. The page does the rest (export.py). Everything
that is not linear (recipes, closures, clamps, lid angles) stays here, in the animator's
own code, so the page cannot drift from it.
"""

from __future__ import annotations

import struct
from typing import Any

import numpy as np

FRAME_KIND = 1
AUDIO_KIND = 2
HEAD_SLOTS = ("head_yaw", "head_pitch", "head_roll")


def _sparse(flat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    rows = np.asarray(flat, np.float64).reshape(-1, 3)
    index = np.flatnonzero(np.any(rows != 0.0, axis=1))
    return index.astype(np.uint32), rows[index].astype(np.float32)


class FrameLayout:
    """Which number of a frame drives what, and how to compute a frame from channel weights."""

    def __init__(self, animator: Any) -> None:
        self.animator = animator
        self.rig = getattr(animator, "rig", None)
        self.model = animator.model
        self.targets: list[tuple[str, np.ndarray, dict[str, np.ndarray]]] = []
        """(name, flat skin delta, {mesh part: flat vertex delta})"""
        if self.rig is not None:
            rig = self.rig
            self.skin_base = rig.base.reshape(-1, 3)
            for k, name in enumerate(rig.names):
                meshes = {part: deltas[k] for part, deltas in rig.mesh_deltas.items()}
                self.targets.append((name, rig.deltas[k], meshes))
            self.threshold = 1e-4  # the rig applies only weights above this
        else:
            a = animator
            self.skin_base = a.base.reshape(-1, 3)
            mask = np.repeat(a.closure_mask, 3)
            for name, delta in zip(a.viseme_names, a.viseme_deltas, strict=True):
                self.targets.append((name, delta, {}))
            for name, delta in zip(a.emotion_names, a.emotion_deltas, strict=True):
                self.targets.append((name, delta * (1.0 - mask), {}))
                self.targets.append((f"{name}@closure", delta * mask, {}))
            self.targets.append(("breath", a.breath_delta, {}))
            self.threshold = 0.0
        self.lids = [p.name for p in self.model.parts if p.kind == "lid"]
        self.eyes = [p for p in self.model.parts if p.kind == "eye"]
        self.slots = [f"target:{name}" for name, _, _ in self.targets]
        self.slots += ["jaw", *(f"lid:{name}" for name in self.lids)]
        self.slots += [f"eye:{p.name}:{axis}" for p in self.eyes for axis in ("x", "y")]
        self.slots += list(HEAD_SLOTS)
        from mimika.plugins.nurbs import PIVOT

        self.pivot = np.asarray(PIVOT, np.float64)
        self._values = np.zeros(len(self.slots), np.float32)

    def transform_of(self, part: Any) -> dict[str, Any] | None:
        """How the page moves a part rigidly (eyes by gaze, the jaw by its angle); None: not."""
        if part.kind == "eye":
            centre = [float(c) for c in part.params["centre"]]
            return {"type": "eye", "centre": centre, "slot": self.slots.index(f"eye:{part.name}:x")}
        if part.kind == "jaw":
            hinge = part.params.get("hinge", self.model.info.get("jaw_hinge", (0.0, 0.0, 0.0)))
            return {"type": "jaw", "hinge": [float(c) for c in hinge]}
        if part.kind == "lid":
            return {"type": "lid", "slot": self.slots.index(f"lid:{part.name}")}
        return None

    def export_targets(self, blob: Any) -> list[dict[str, Any]]:
        out = []
        for name, delta, meshes in self.targets:
            index, values = _sparse(delta)
            entry: dict[str, Any] = {
                "name": name,
                "index": blob.array(index, "<u4"),
                "delta": blob.array(values, "<f4"),
            }
            moved = {}
            for part, mesh_delta in meshes.items():
                mi, mv = _sparse(mesh_delta)
                if len(mi):
                    moved[part] = {"index": blob.array(mi, "<u4"), "delta": blob.array(mv, "<f4")}
            if moved:
                entry["meshes"] = moved
            out.append(entry)
        return out

    def values(self, weights: dict[str, float]) -> np.ndarray:
        """The frame's numbers (float32) for the track's channel weights."""
        out = self._values
        n = len(self.targets)
        a = self.animator
        gaze = (weights.get("gaze_x", 0.0), weights.get("gaze_y", 0.0))
        turns = [gaze] * len(self.eyes)
        if self.rig is not None:
            arkit = self.rig.arkit_weights(weights)
            out[:n] = self.rig.lids(arkit)  # the skin as the animator poses it: a blink wins over eyeLook
            out[n] = 0.0
            if hasattr(self.rig, "eye_turn"):  # each eyeball by its own eyeLook weights
                turns = [
                    self.rig.eye_turn(arkit, "L" if p.params["centre"][0] > 0 else "R") for p in self.eyes
                ]
        else:
            closure = min(1.0, sum(weights.get(c, 0.0) for c in a.closure_names))
            k = 0
            for name in a.viseme_names:
                out[k] = weights.get(name, 0.0)
                k += 1
            for name in a.emotion_names:
                w = weights.get(name, 0.0)
                out[k], out[k + 1] = w, w * (1.0 - closure) if closure > 0.0 else w
                k += 2
            out[k] = weights.get("breath", 0.0)
            out[n] = a.jaw_degrees(weights)
            upper, lower = a._lid_angles(weights)
            for j, name in enumerate(self.lids):
                part = self.model.part(name)
                side = upper if part.params["side"] == "upper" else lower
                out[n + 1 + j] = side[part.params["eye"]]
        k = n + 1 + len(self.lids)
        for x, y in turns:
            out[k], out[k + 1] = x, y
            k += 2
        for j, name in enumerate(HEAD_SLOTS):
            out[k + j] = weights.get(name, 0.0)
        return out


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
