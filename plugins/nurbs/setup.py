"""The animator's slow set-up, kept between runs: the seams' welds (projections onto the
other surface, 1 s for the fitted head) and the adaptive detail's error trees (0.6 s), by a
digest of all they are computed from (pipeline/cache.py). A warm start loads them in a few
milliseconds."""

from __future__ import annotations

import numpy as np

from mimika.pipeline.api import digest, load_arrays, save_arrays

from .detail import DetailTree, tree_from_errors
from .model import HeadModel
from .weld import Weld

KIND = "nurbs-setup"
VERSION = 2
"""Raised when what is kept (or how it is computed) changes: older entries are ignored."""


def setup_key(
    model: HeadModel, sizes: dict[str, tuple[int, int]], targets: list[np.ndarray], detail: str
) -> str:
    """What the welds and the trees depend on: the skin nets, knots and masks, the grid sizes,
    the targets that pose them, and the detail mode."""
    parts: list[object] = [VERSION, detail, sorted(sizes.items()), model.info.get("welds")]
    for part in model.parts:
        if part.kind in ("head", "skin"):
            texture = part.texture
            masked = texture is not None and texture.ndim == 3 and texture.shape[2] == 4
            alpha = texture[..., 3] if texture is not None and masked else None  # (None: mypy)
            parts += [part.name, part.control, part.weights, part.knots_u, part.knots_v, alpha]
    return digest(*parts, *targets)


def load_setup(key: str) -> tuple[list[Weld], dict[str, DetailTree]] | None:
    stored = load_arrays(KIND, key)
    if stored is None:
        return None
    try:
        welds = [
            Weld(
                stored[f"weld{k}.vertex"],
                stored[f"weld{k}.weight"],
                stored[f"weld{k}.index"],
                stored[f"weld{k}.basis"],
                float(stored[f"weld{k}.sign"]),
            )
            for k in range(int(stored["welds"]))
        ]
        trees = {
            str(name): tree_from_errors(stored[f"tree.{name}.distance"], stored[f"tree.{name}.angle"])
            for name in stored["trees"]
        }
    except (KeyError, ValueError):  # not what this version keeps: compute again
        return None
    return welds, trees


def save_setup(key: str, welds: list[Weld], trees: dict[str, DetailTree]) -> None:
    arrays: dict[str, np.ndarray] = {"welds": np.array(len(welds)), "trees": np.array(sorted(trees))}
    for k, weld in enumerate(welds):
        for field in ("vertex", "weight", "index", "basis"):
            arrays[f"weld{k}.{field}"] = getattr(weld, field)
        arrays[f"weld{k}.sign"] = np.array(weld.sign)
    for name, tree in trees.items():
        arrays[f"tree.{name}.distance"] = tree.distance
        arrays[f"tree.{name}.angle"] = tree.angle
    save_arrays(KIND, key, arrays)
