"""The head model file: NURBS parts, targets and regions, stored in one .npz (docs/head-format.md).

Arrays are stored under slash-separated keys; everything else (names, degrees,
colours, eyelid angles) is one JSON document under the key "meta".
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np

from mimika.pipeline.api import ConfigError

from .surface import NurbsSurface

FORMAT = "mimika-head"
VERSION = 1


@dataclass
class Part:
    """One part of the model. `kind`: "head", "skin" (more skin surfaces posed by the same
    targets), "eye", "lid", "jaw", "static" or "mesh" (a triangle mesh, moved by vertex deltas)."""

    name: str
    kind: str
    control: np.ndarray
    weights: np.ndarray
    knots_u: np.ndarray
    knots_v: np.ndarray
    degree_u: int
    degree_v: int
    closed_u: bool = False
    texture: np.ndarray | None = None
    color: tuple[float, float, float] = (0.8, 0.8, 0.8)
    specular: float = 0.2
    shininess: float = 24.0
    params: dict = field(default_factory=dict)
    """Kind-specific: an eye's centre and radius; a lid's eye, side and angles."""
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    """Kind-specific arrays: a "mesh" part's `triangles` (T, 3) and `normals` (N, 3); its
    vertices are `control` (N, 1, 3)."""

    def surface(self, control: np.ndarray | None = None) -> NurbsSurface:
        return NurbsSurface(
            self.control if control is None else control,
            self.weights,
            self.knots_u,
            self.knots_v,
            self.degree_u,
            self.degree_v,
            closed_u=self.closed_u,
        )


@dataclass
class Target:
    """A sparse displacement of the head's control points: flat indices i*m + j and (k, 3) deltas."""

    name: str
    kind: str  # "viseme" or "emotion"
    index: np.ndarray
    delta: np.ndarray
    regions: tuple[str, ...] = ()
    lids: dict[str, float] = field(default_factory=dict)
    """Degrees added to the eyelid margins: {"upper": +10 (opens), "lower": +5 (raises)}."""
    dominates: tuple[str, ...] = ()
    """Regions where this target, when active, suppresses the emotions (lip closure)."""
    jaw: float = 0.0
    """Degrees the jaw opens at weight 1; parts of kind "jaw" (the lower teeth) turn with it."""
    meshes: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    """Mesh part name -> (vertex indices, (k, 3) deltas) this target moves it by at weight 1."""


@dataclass
class HeadModel:
    name: str
    parts: list[Part]
    targets: dict[str, Target]
    regions: dict[str, np.ndarray]
    """Region name -> flat indices into the head net."""
    info: dict = field(default_factory=dict)
    """Mouth geometry and other facts the animator and tests use (see docs/head-format.md)."""

    @property
    def head(self) -> Part:
        return next(p for p in self.parts if p.kind == "head")

    def part(self, name: str) -> Part:
        return next(p for p in self.parts if p.name == name)


def save_model(model: HeadModel, path: Path) -> None:
    arrays: dict[str, np.ndarray] = {}
    parts_meta = []
    for p in model.parts:
        key = f"part/{p.name}"
        arrays[f"{key}/control"] = p.control.astype(np.float64)
        arrays[f"{key}/weights"] = p.weights.astype(np.float64)
        arrays[f"{key}/knots_u"] = np.asarray(p.knots_u, np.float64)
        arrays[f"{key}/knots_v"] = np.asarray(p.knots_v, np.float64)
        if p.texture is not None:
            arrays[f"{key}/texture"] = p.texture.astype(np.uint8)
        for name, array in p.arrays.items():
            arrays[f"{key}/array/{name}"] = array
        parts_meta.append(
            {
                "name": p.name,
                "kind": p.kind,
                "degree_u": p.degree_u,
                "degree_v": p.degree_v,
                "closed_u": p.closed_u,
                "color": list(p.color),
                "specular": p.specular,
                "shininess": p.shininess,
                "params": p.params,
                "arrays": sorted(p.arrays),
            }
        )
    targets_meta = []
    for t in model.targets.values():
        arrays[f"target/{t.name}/index"] = t.index.astype(np.int64)
        arrays[f"target/{t.name}/delta"] = (
            t.delta if t.delta.dtype == np.float32 else t.delta.astype(np.float64)
        )
        for part, (index, delta) in t.meshes.items():
            arrays[f"target/{t.name}/mesh/{part}/index"] = index.astype(np.int32)
            arrays[f"target/{t.name}/mesh/{part}/delta"] = delta.astype(np.float32)
        targets_meta.append(
            {
                "name": t.name,
                "kind": t.kind,
                "regions": list(t.regions),
                "lids": t.lids,
                "dominates": list(t.dominates),
                "jaw": t.jaw,
                "meshes": sorted(t.meshes),
            }
        )
    for name, idx in model.regions.items():
        arrays[f"region/{name}"] = idx.astype(np.int64)
    meta = {
        "format": FORMAT,
        "version": VERSION,
        "name": model.name,
        "parts": parts_meta,
        "targets": targets_meta,
        "regions": list(model.regions),
        "info": model.info,
    }
    arrays["meta"] = np.array(json.dumps(meta, indent=1))
    path.parent.mkdir(parents=True, exist_ok=True)
    # every key holds a "/" or is "meta", so none can be taken for savez's allow_pickle
    np.savez_compressed(path, **cast("dict[str, Any]", arrays))


def load_model(path: Path) -> HeadModel:
    """Read a model file; a missing or malformed one is a ConfigError naming the file."""
    try:
        data = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise ConfigError(f"head model file '{path}' does not exist") from None
    except (OSError, ValueError) as exc:
        raise ConfigError(f"head model file '{path}' is not a readable .npz: {exc}") from None
    try:
        meta = json.loads(str(data["meta"]))
        if meta.get("format") != FORMAT:
            raise ConfigError(
                f"head model file '{path}': format is {meta.get('format')!r}, expected '{FORMAT}'"
            )
        parts = []
        for pm in meta["parts"]:
            key = f"part/{pm['name']}"
            parts.append(
                Part(
                    name=pm["name"],
                    kind=pm["kind"],
                    control=data[f"{key}/control"],
                    weights=data[f"{key}/weights"],
                    knots_u=data[f"{key}/knots_u"],
                    knots_v=data[f"{key}/knots_v"],
                    degree_u=int(pm["degree_u"]),
                    degree_v=int(pm["degree_v"]),
                    closed_u=bool(pm["closed_u"]),
                    texture=data.get(f"{key}/texture", None),
                    color=tuple(pm["color"]),
                    specular=float(pm["specular"]),
                    shininess=float(pm["shininess"]),
                    params=pm.get("params", {}),
                    arrays={a: data[f"{key}/array/{a}"] for a in pm.get("arrays", [])},
                )
            )
        targets = {}
        for tm in meta["targets"]:
            name = tm["name"]
            targets[name] = Target(
                name=name,
                kind=tm["kind"],
                index=data[f"target/{name}/index"],
                delta=data[f"target/{name}/delta"],
                regions=tuple(tm["regions"]),
                lids={k: float(v) for k, v in tm.get("lids", {}).items()},
                dominates=tuple(tm.get("dominates", ())),
                jaw=float(tm.get("jaw", 0.0)),
                meshes={
                    m: (data[f"target/{name}/mesh/{m}/index"], data[f"target/{name}/mesh/{m}/delta"])
                    for m in tm.get("meshes", [])
                },
            )
        regions = {name: data[f"region/{name}"] for name in meta["regions"]}
    except KeyError as exc:
        raise ConfigError(f"head model file '{path}' lacks {exc}") from None
    model = HeadModel(meta["name"], parts, targets, regions, meta.get("info", {}))
    if sum(p.kind == "head" for p in parts) != 1:
        raise ConfigError(f"head model file '{path}' must have exactly one part of kind 'head'")
    return model


def classic_model_path() -> Path:
    """The hand-built 748-point head, the paper's figure (`model: classic`)."""
    return Path(__file__).resolve().parent / "models" / "head.npz"


def default_model_path() -> Path:
    """The head `model: head` names: the fitted one."""
    return ict_model_path()


def ict_model_path() -> Path:
    """The head fitted to the ICT Face Model (tools/fit_head.py)."""
    return Path(__file__).resolve().parent / "models" / "ict.npz"


def builtin_model_paths() -> dict[str, Path]:
    """The models this package ships, by the names the registry gives them; also what an
    animator built without a registry (a library caller) can name."""
    return {"head": default_model_path(), "classic": classic_model_path(), "ict": ict_model_path()}
