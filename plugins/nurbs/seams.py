"""The fitted head's seams, set up once per animator: which surfaces are welded where, and
each weld's frames for the neutral net and the targets that move the other surface there."""

from __future__ import annotations

from typing import Any

import numpy as np

from .fitting import Grid
from .model import HeadModel
from .rig import ArkitRig
from .surface import grid_uv
from .weld import Weld, make_weld


def weld_seams(
    model: HeadModel,
    rig: ArkitRig | None,
    sizes: dict[str, tuple[int, int]],
    tess: dict[str, Any],
    known: list[Weld] | None = None,
) -> tuple[list[tuple[int, int, Weld]], list[tuple[np.ndarray, np.ndarray, np.ndarray]]]:
    """(part slot, the other part's skin index, weld) for each seam the model names in info
    "welds" (pairs of skin part names, welded both ways). Each weld's frames (the other
    surface's point and tangents at its rows) are kept for the neutral net and per target
    that moves the other surface there: a pose's frame is their weighted sum (eq. 11 again),
    where gathering the posed net each frame cost 1-2 ms. `known`: the welds, in this order,
    made before for the same nets and sizes."""
    if rig is None:
        return [], []
    slot = {p.name: k for k, p in enumerate(model.parts)}
    skin = {p.name: k for k, p in enumerate(rig.skin)}
    welds: list[tuple[int, int, Weld]] = []
    frames = []
    for pair in model.info.get("welds", []):
        for a, b in (pair, pair[::-1]):
            pa, pb = model.part(a), model.part(b)
            if pa.texture is None or pb.texture is None or pa.texture.shape[-1] != 4:
                continue
            if known is not None:  # made on an earlier run (the animator's set-up cache)
                weld = known[len(welds)]
            else:
                nu, nv = sizes[a]
                neutral = tess[a].evaluate()
                grid = neutral[:, :3].reshape(nu, nv, 3)
                edge = float(np.median(np.linalg.norm(np.diff(grid, axis=0), axis=2)))
                texel = edge * (nu - 1) / pa.texture.shape[1]
                weld = make_weld(
                    neutral, grid_uv(nu, nv), pa.texture[..., 3], texel,
                    Grid(pb.knots_u, pb.knots_v), pb.control, pb.texture[..., 3],
                )  # fmt: skip
            welds.append((slot[a], skin[b], weld))
            frames.append(_frames(rig, weld, skin[b]))
    return welds, frames


def _frames(rig: ArkitRig, weld: Weld, other: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(neutral frame (K*9,), target rows (T,), their frames (T, K*9)) of a weld toward skin
    part `other`, for the targets whose displacement reaches the weld's control points."""
    lo, hi = 3 * rig.offsets[other], 3 * rig.offsets[other + 1]
    shape = rig.skin[other].control.shape
    base = weld.frame(rig.skin[other].control).reshape(-1)
    used = np.unique(weld.index)
    rows = [k for k in range(len(rig.names)) if np.any(rig.deltas[k, lo:hi].reshape(-1, 3)[used])]
    frames = [weld.frame(rig.deltas[k, lo:hi].reshape(shape)).reshape(-1) for k in rows]
    return base, np.array(rows, np.int64), np.array(frames).reshape(len(rows), base.size)
