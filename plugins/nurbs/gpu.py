"""The animator's face for a renderer that poses and tessellates it on the GPU (the web page):
the model once, in one compact binary (nets, basis, targets, textures), then a few numbers a
frame (FrameLayout). This is NurbsAnimator's GpuFace capability (pipeline/capabilities.py).

The page tessellates on its GPU what the `nurbs` animator tessellates on the CPU, so it
gets what the animator's tessellators hold: each NURBS part's homogeneous control net and
its basis and first-derivative values at the uniform parameters (sparse: the few nonzero
columns of each row, found once here so the page and the GL renderer use the same
numbers), which triangles of the grid are kept (a bit per triangle), the vertices whose
normal comes from a neighbour (poles), and the weld offsets of the fitted head's seams.
Posing stays linear on the page: the skin nets are one flat vector, base plus a sparse
delta per target times a coefficient of the frame (FrameLayout says how the animator's
channel weights become those coefficients); eyes and the jaw turn rigidly; eyelids take
their net from a table of nets sampled over the margin angle; mesh parts (teeth, gums)
add sparse vertex deltas.

Layout: b"MIMK", uint32 version, uint32 header bytes, the header (UTF-8 JSON), then the
arrays, each 8-byte aligned, at the offsets the header gives ({"offset", "dtype",
"shape"}, or {"offset", "bytes", "png": true} for a texture). Since version 2 the target
deltas are int16 with a "scale" (value = step x scale; since version 3 skin_base too),
ascending indices their "steps", other indices uint16 where they fit (or, for a skin part's
own triangles, int16 steps from one to the next), and a skin part carries only its weights
("net_weights"): its points are its slice of skin_base.
"""

from __future__ import annotations

import io
import json
import logging
import struct
from typing import Any

import numpy as np
from PIL import Image

from mimika.pipeline.api import ConfigError, PartTopology, near_alpha

from .primitives import PIVOT, lid_net

log = logging.getLogger(__name__)

MAGIC = b"MIMK"
VERSION = 3
LID_STEP_DEGREES = 2.0
"""Spacing of the eyelid net table: a lid's net is smooth in its margin angle, so linear
interpolation between 2-degree samples is within a few micrometres of the rebuilt net."""


class _Blob:
    """Arrays appended to one buffer, each 8-byte aligned, described for the header."""

    def __init__(self) -> None:
        self.data = bytearray()

    def _align(self) -> int:
        self.data.extend(b"\0" * (-len(self.data) % 8))
        return len(self.data)

    def array(self, values: np.ndarray, dtype: str) -> dict[str, Any]:
        array = np.ascontiguousarray(values, dtype=dtype)
        offset = self._align()
        self.data.extend(array.astype(array.dtype.newbyteorder("<"), copy=False).tobytes())
        return {"offset": offset, "dtype": dtype, "shape": list(array.shape)}

    def quantized(self, values: np.ndarray) -> dict[str, Any]:
        """Values as int16 steps of `scale` (their largest over 32767: under a micrometre for
        a target's deltas, a few for a mesh's positions), half the bytes of float32, and
        they gzip better."""
        values = np.asarray(values, np.float64)
        largest = float(np.abs(values).max()) if values.size else 0.0
        scale = largest / 32767.0 if largest > 0 else 1.0
        entry = self.array(np.round(values / scale), "<i2")
        entry["scale"] = scale
        return entry

    def indices(self, values: np.ndarray) -> dict[str, Any]:
        """Indices as uint16 where they all fit (the page reads them back as uint32)."""
        values = np.asarray(values)
        small = not values.size or int(values.max()) < 65536
        return self.array(values, "<u2" if small else "<u4")

    def ascending(self, values: np.ndarray) -> dict[str, Any]:
        """Ascending indices (a sparse target's rows) as their steps, mostly 1: a byte each
        where every step fits one, and gzip takes the rest (the page sums them back)."""
        values = np.asarray(values, np.int64)
        steps = np.diff(values, prepend=0)
        if values.size and (steps.min() < 0 or steps.max() >= 65536):
            return self.indices(values)
        entry = self.array(steps, "<u1" if not values.size or steps.max() < 256 else "<u2")
        entry["steps"] = True
        return entry

    def differences(self, values: np.ndarray) -> dict[str, Any]:
        """Indices that wander little from one to the next (an adaptive grid's triangles, in
        grid order) as int16 steps: gzip takes a third of their bytes (the page sums them)."""
        values = np.asarray(values, np.int64)
        steps = np.diff(values, prepend=0)
        if values.size and (steps.min() < -32768 or steps.max() > 32767):
            return self.indices(values)
        entry = self.array(steps, "<i2")
        entry["steps"] = True
        return entry

    def png(self, image: np.ndarray) -> dict[str, Any]:
        out = io.BytesIO()
        Image.fromarray(np.ascontiguousarray(image, dtype=np.uint8)).save(out, format="PNG", compress_level=6)
        offset = self._align()
        self.data.extend(out.getvalue())
        return {"offset": offset, "bytes": len(out.getvalue()), "png": True}


def sparse_basis(b: np.ndarray, db: np.ndarray) -> np.ndarray:
    """(rows, K, 3) float32 of (column, value, derivative) for each row's nonzero columns,
    K the most any row has; unused entries are column 0 with values 0."""
    nonzero = (b != 0) | (db != 0)
    k = max(1, int(nonzero.sum(axis=1).max()))
    out = np.zeros((b.shape[0], k, 3), np.float32)
    for row in range(b.shape[0]):
        cols = np.flatnonzero(nonzero[row])
        out[row, : len(cols), 0] = cols
        out[row, : len(cols), 1] = b[row, cols]
        out[row, : len(cols), 2] = db[row, cols]
    return out


def kept_triangles(indices: np.ndarray, nu: int, nv: int) -> tuple[np.ndarray | None, np.ndarray]:
    """A bit per triangle of the full nu x nv grid (two per cell, in grid order) for the
    triangles `indices` keeps, and those triangles in the order the page builds them from the
    bits; (None, `indices`) when `indices` is not a subset of that grid."""
    i, j = np.meshgrid(np.arange(nu - 1), np.arange(nv - 1), indexing="ij")
    a = (i * nv + j).ravel()
    full = np.stack([np.stack([a, a + nv, a + nv + 1], 1), np.stack([a, a + nv + 1, a + 1], 1)], 1)
    full = full.reshape(-1, 3).astype(np.int64)
    n = nu * nv

    def keys(t: np.ndarray) -> np.ndarray:
        return (t[:, 0] * n + t[:, 1]) * n + t[:, 2]

    given = np.asarray(indices, np.int64).reshape(-1, 3)
    mask = np.isin(keys(full), keys(given))
    if int(mask.sum()) != len(given):
        return None, given
    return np.packbits(mask, bitorder="little"), full[mask]


def apart_bits(topo: PartTopology, triangles: np.ndarray, uv: np.ndarray, strands: bool) -> np.ndarray:
    """For a part with a trimming alpha: a bit per triangle, in the page's order, for those
    GLScene draws apart: a strands part's short of full coverage (blended; the others opaque),
    another's near a cut (the discarding shader; the others the plain one)."""
    alpha = np.asarray(topo.texture)[..., 3]
    return np.packbits(near_alpha(alpha, uv, triangles, 255 if strands else 128), bitorder="little")


def gpu_model(animator: Any, view: dict[str, Any], occlusion: list[np.ndarray] | None) -> bytes:
    """The animator's model as the page's binary, `view` (camera, lights, background) in its
    header. Needs weighted blending: midpoint blending does not pose linearly."""
    if getattr(animator.config, "blend", "weighted") != "weighted":
        raise ConfigError(
            "renderer.use web: needs animator.blend: weighted (midpoint blending is not linear)"
        )
    layout = FrameLayout(animator)
    blob = _Blob()
    topology = animator.topology()
    welds = {item[0]: item for item in getattr(animator, "_welds", []) if hasattr(item[-1], "basis")}
    skin_slots = [k for k, p in enumerate(animator.model.parts) if p.kind in ("head", "skin")]
    parts = []
    skin_offset = 0
    for slot, (part, topo) in enumerate(zip(animator.model.parts, topology, strict=True)):
        channels = int(np.shape(topo.texture)[-1]) if topo.texture is not None else 0
        entry: dict[str, Any] = {
            "name": part.name,
            "kind": part.kind,
            "color": [float(c) for c in topo.color],
            "specular": float(topo.specular),
            "shininess": float(topo.shininess),
            "transform": layout.transform_of(part),
            "shader": topo.shading,  # the program plugins/gl's GLScene draws it with
        }
        if topo.shell:  # drawn before what it covers, as GLScene does
            entry["shell"] = True
        if topo.two_sided:  # its back faces drawn too, lit from the inside
            entry["two_sided"] = True
        if topo.cards:  # lit without the rim light (the lashes)
            entry["cards"] = True
        strands = topo.strands and channels == 4
        if strands:  # short of full coverage blended over the rest, as GLScene draws them
            entry["strands"] = True
        if topo.texture is not None:
            entry["texture"] = blob.png(np.asarray(topo.texture))
            entry["channels"] = channels
        drawn = animator.drawn_rows(part.name)  # an adaptive part's vertices: rows of its grid
        if occlusion is not None and len(occlusion[slot]):
            values = occlusion[slot]
            if drawn is not None:  # the page's vertices are grid rows (it keeps those its triangles use)
                values = np.zeros(animator._tess[part.name].vertex_count, np.float32)
                values[drawn] = occlusion[slot]
            entry["occlusion"] = blob.array(np.round(np.clip(values, 0, 1) * 255), "<u1")
        if part.kind == "mesh":  # as the animator draws it (decimated, plugins/nurbs/decimate.py)
            neutral = animator.mesh_neutral(part.name)
            entry["positions"] = blob.quantized(neutral[:, :3])  # steps of a few micrometres
            entry["normals"] = blob.quantized(neutral[:, 3:])
            entry["indices"] = blob.differences(topo.indices.reshape(-1))
            if topo.texture is not None:  # a textured mesh's own uv (the lash cards)
                entry["uv"] = blob.array(topo.uv, "<f4")
            if channels == 4:
                apart = apart_bits(topo, topo.indices.reshape(-1, 3), topo.uv, strands)
                entry["blended" if strands else "edge"] = blob.array(apart, "<u1")
            parts.append(entry)
            continue
        tess = animator._tess[part.name]
        nu, nv = tess.nu, tess.nv
        entry["grid"] = [nu, nv]
        entry["net_shape"] = [tess.n, tess.m]
        if part.kind in ("head", "skin"):  # its points are in skin_base: its weights suffice
            entry["net_weights"] = blob.array(tess.base_weights, "<f4")
        else:
            net = np.concatenate(
                [tess.base_points * tess.base_weights[..., None], tess.base_weights[..., None]], -1
            )
            entry["net"] = blob.array(net, "<f4")
        entry["basis_u"] = blob.array(sparse_basis(tess.buu[:nu], tess.buu[nu:]), "<f4")
        entry["basis_v"] = blob.array(sparse_basis(tess.bvv[:nv], tess.bvv[nv:]), "<f4")
        entry["closed_u"] = bool(tess.closed_u)
        if tess._fix_dst is not None:
            entry["normal_from"] = blob.array(np.stack([tess._fix_dst, tess._fix_src], 1), "<u4")
        indices, uv = topo.indices, topo.uv
        if drawn is not None:
            indices, uv = drawn[indices.astype(np.int64)], _grid_uv(nu, nv)
        bits, triangles = kept_triangles(indices, nu, nv)
        if bits is not None:
            entry["kept"] = blob.array(bits, "<u1")
        else:
            entry["indices"] = blob.differences(indices.reshape(-1))
        if not np.array_equal(uv, _grid_uv(nu, nv)):
            entry["uv"] = blob.array(uv, "<f4")
        if channels == 4:
            entry["blended" if strands else "edge"] = blob.array(
                apart_bits(topo, triangles, uv, strands), "<u1"
            )
        if slot in welds:
            _, other, weld = welds[slot]
            entry["weld"] = {
                "other": skin_slots[other],  # the part whose posed net the seam follows
                "vertex": blob.indices(weld.vertex),
                "weight": blob.array(weld.weight.reshape(-1), "<f4"),
                "index": blob.indices(weld.index),
                "basis": blob.quantized(weld.basis),  # values of at most 1: steps of 3e-5
                "sign": float(weld.sign),
            }
        if part.kind in ("head", "skin"):
            entry["skin_offset"] = skin_offset  # its points' place in the posed skin vector
            skin_offset += tess.n * tess.m
        if part.kind == "lid":
            entry["lid_table"] = _lid_table(part, blob)
        parts.append(entry)
    header = {
        "format": "mimika-web-model",
        "version": VERSION,
        "name": animator.model.name,
        "parts": parts,
        "skin_base": blob.quantized(layout.skin_base),  # steps of 8 micrometres: 40 kB less
        "targets": layout.export_targets(blob),
        "frame": layout.slots,
        "threshold": layout.threshold,
        "pivot": [float(x) for x in layout.pivot],
        "view": view,
    }
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * (-(len(text) + 12) % 8)
    return MAGIC + struct.pack("<II", VERSION, len(text)) + text + bytes(blob.data)


def _grid_uv(nu: int, nv: int) -> np.ndarray:
    u, v = np.meshgrid(np.linspace(0, 1, nu), np.linspace(0, 1, nv), indexing="ij")
    return np.stack([u.ravel(), v.ravel()], 1).astype(np.float32)


def _lid_table(part: Any, blob: _Blob) -> dict[str, Any]:
    """The lid's homogeneous net at every LID_STEP_DEGREES of margin from fully down to fully
    up; the page interpolates between the two samples round the frame's margin."""
    low, high = -60.0, 60.0  # the margins reach about -35 to +45 (open, closed, emotions, gaze)
    angles = np.arange(low, high + LID_STEP_DEGREES / 2, LID_STEP_DEGREES)
    w = part.weights[..., None]
    nets = np.stack([np.concatenate([lid_net(part.params, a) * w, w], -1) for a in angles])
    return {"first": low, "step": LID_STEP_DEGREES, "nets": blob.array(nets, "<f4")}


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
            mesh_deltas = {part: animator.mesh_deltas(part) for part in rig.mesh_deltas}
            for k, name in enumerate(rig.names):
                meshes = {part: deltas[k] for part, deltas in mesh_deltas.items()}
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
        self.pivot = np.asarray(PIVOT, np.float64)
        self._values = np.zeros(len(self.slots), np.float32)

    def transform_of(self, part: Any) -> dict[str, Any] | None:
        """How the page moves a part rigidly (eyes by gaze, the jaw by its angle), or keeps it
        still while the head turns (the bust); None: with the head."""
        if part.kind == "eye":
            centre = [float(c) for c in part.params["centre"]]
            return {"type": "eye", "centre": centre, "slot": self.slots.index(f"eye:{part.name}:x")}
        if part.kind == "jaw":
            hinge = part.params.get("hinge", self.model.info.get("jaw_hinge", (0.0, 0.0, 0.0)))
            return {"type": "jaw", "hinge": [float(c) for c in hinge]}
        if part.kind == "lid":
            return {"type": "lid", "slot": self.slots.index(f"lid:{part.name}")}
        if part.params.get("body"):  # drawn without the head's matrix (the bust)
            return {"type": "body"}
        return None

    def export_targets(self, blob: Any) -> list[dict[str, Any]]:
        out = []
        for name, delta, meshes in self.targets:
            index, values = _sparse(delta)
            entry: dict[str, Any] = {
                "name": name,
                "index": blob.ascending(index),
                "delta": blob.quantized(values),
            }
            moved = {}
            for part, mesh_delta in meshes.items():
                mi, mv = _sparse(mesh_delta)
                if len(mi):
                    moved[part] = {"index": blob.ascending(mi), "delta": blob.quantized(mv)}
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
