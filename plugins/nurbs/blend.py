"""Combining target control nets: the paper's morphing (def. 1-2) and blending (def. 3).

`weighted_pose` is weighted morphing (eq. 11) for many weights at once: the base net
plus each target's displacement times its weight, with lip closure allowed to
suppress the emotions in the regions it dominates. `midpoint_blend` is definition 3,
vectorised over control points; `midpoint_blend_reference` is the definition
written out literally, point by point, for the tests.
"""

from __future__ import annotations

import numpy as np


def morph_steps(start: np.ndarray, end: np.ndarray, steps: int, weight: float = 100.0) -> list[np.ndarray]:
    """Definition 1-2: the k intermediate nets from `start` toward `end`, going `weight`% of the way."""
    delta = (end - start) / steps * (weight / 100.0)  # eq. (9), (11)
    nets, current = [], start.copy()
    for _ in range(steps):
        current = current + delta  # eq. (10)
        nets.append(current)
    return nets


def weighted_pose(
    base: np.ndarray,
    viseme_weights: np.ndarray,
    viseme_deltas: np.ndarray,
    emotion_weights: np.ndarray,
    emotion_deltas: np.ndarray,
    closure: float = 0.0,
    closure_mask: np.ndarray | None = None,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """base (P, 3) + sum w_k d_k; emotions scaled by (1 - closure) where closure_mask (P,) is 1."""
    flat = base.reshape(-1)
    if out is None:
        out = np.empty_like(flat)
    np.copyto(out, flat)
    if len(viseme_weights):
        out += viseme_weights @ viseme_deltas
    if len(emotion_weights):
        emotion = emotion_weights @ emotion_deltas
        if closure > 0.0 and closure_mask is not None:
            emotion *= 1.0 - min(closure, 1.0) * np.repeat(closure_mask, 3)
        out += emotion
    return out.reshape(base.shape)


def midpoint_blend(points: np.ndarray) -> np.ndarray:
    """Definition 3 for every control point at once. points (S, P, 3), surface 0 dominant -> (P, 3)."""
    first = points[0]
    current = points
    while current.shape[0] > 1:
        dominant = current[0]
        mids = 0.5 * (dominant[None] + current[1:])  # segments from the dominant point to each other
        # next dominant: the midpoint nearest the first step's dominant point
        nearest = np.argmin(np.linalg.norm(mids - first[None], axis=2), axis=0)  # (P,)
        order = np.arange(mids.shape[0])[:, None]
        is_first = order == nearest[None]
        rest_rank = np.cumsum(~is_first, axis=0)  # others keep their order after the dominant
        rank = np.where(is_first, 0, rest_rank)
        reordered = np.empty_like(mids)
        np.put_along_axis(reordered, np.broadcast_to(rank[..., None], mids.shape), mids, axis=0)
        current = reordered
    same = np.all(np.abs(points - first[None]) == 0, axis=(0, 2))
    result = current[0]
    result[same] = first[same]
    return result


def midpoint_blend_reference(
    points: list[list[tuple[float, float, float]]],
) -> list[tuple[float, float, float]]:
    """Definition 3, literally: points[s][i] is control point i of surface s; surface 0 dominates."""
    result = []
    for i in range(len(points[0])):
        pts = [np.asarray(surface[i], float) for surface in points]
        if all(np.array_equal(p, pts[0]) for p in pts):
            result.append(tuple(pts[0]))
            continue
        first_dominant = pts[0]
        dominant, others = pts[0], pts[1:]
        while others:
            mids = [(dominant + q) / 2.0 for q in others]
            if len(mids) == 1:
                dominant, others = mids[0], []
                break
            distances = [float(np.linalg.norm(q - first_dominant)) for q in mids]
            k = distances.index(min(distances))
            dominant = mids[k]
            others = mids[:k] + mids[k + 1 :]
        result.append(tuple(dominant))
    return result
