"""Fewer triangles for the mesh parts (the teeth and gums a model keeps as meshes).

ICT's teeth and gums are 14,500 triangles, a third of the fitted head, for something a
portrait shows over a few thousand pixels. They are decimated once per animator by quadric
edge collapse (fast-simplification: Garland and Heckbert's method). Each vertex of the
result stands for the cluster of original vertices collapsed into it, and each target moves
it by their mean displacement: the teeth and gums are posed as before (a sum of target
deltas), with fewer rows to pose and draw.
"""

from __future__ import annotations

from dataclasses import dataclass

import fast_simplification
import numpy as np


@dataclass(frozen=True)
class Reduction:
    """A decimated mesh and how it follows its original's targets."""

    triangles: np.ndarray
    """uint32 (T, 3) into the reduced vertices."""
    neutral: np.ndarray
    """(M, 6) float32: the reduced vertices (quadric-optimal positions) and their normals."""
    cluster: np.ndarray
    """(N,) the reduced vertex each original vertex was collapsed into."""
    target_deltas: np.ndarray
    """(K, M * 3) float32: each target's deltas for the reduced vertices (their clusters' means)."""

    def cluster_means(self, values: np.ndarray) -> np.ndarray:
        """(M, ...) per reduced vertex, the mean of the original vertices' (N, ...) `values`
        over its cluster (a part's own occlusion, say)."""
        return cluster_means(values, self.cluster, len(self.neutral))


def decimate(
    points: np.ndarray, normals: np.ndarray, triangles: np.ndarray, deltas: np.ndarray, share: float
) -> Reduction | None:
    """About `share` of the mesh's triangles, with its (K, N * 3) target `deltas` carried over;
    None to draw it whole (share 1, tiny meshes)."""
    triangles = np.asarray(triangles, np.int64).reshape(-1, 3)
    target = round(share * len(triangles))
    if share >= 1.0 or target < 16:
        return None
    points = np.asarray(points, np.float32).reshape(-1, 3)
    faces = triangles.astype(np.int32)
    _, _, collapses = fast_simplification.simplify(points, faces, target_count=target, return_collapses=True)
    merged, reduced, cluster = fast_simplification.replay_simplification(points, faces, collapses)
    cluster = np.asarray(cluster, np.int64)
    count = len(merged)
    mean_normals = cluster_means(np.asarray(normals).reshape(-1, 3), cluster, count)
    mean_normals /= np.maximum(np.linalg.norm(mean_normals, axis=1, keepdims=True), 1e-12)
    neutral = np.concatenate([np.asarray(merged, np.float64), mean_normals], axis=1).astype(np.float32)
    k = len(deltas)  # (K, N * 3) -> (N, K, 3): vertices first
    per_vertex = np.asarray(deltas).reshape(k, -1, 3).transpose(1, 0, 2)
    moved = cluster_means(per_vertex, cluster, count).transpose(1, 0, 2).reshape(k, -1).astype(np.float32)
    return Reduction(np.asarray(reduced, np.uint32).reshape(-1, 3), neutral, cluster, moved)


def cluster_means(values: np.ndarray, cluster: np.ndarray, count: int) -> np.ndarray:
    """(count, ...) means over each cluster of (N, ...) per-vertex values; a vertex the
    simplification dropped altogether (cluster -1: no triangle of the result kept it) counts
    for none."""
    values = np.asarray(values, np.float64)
    kept = cluster >= 0
    flat = values.reshape(len(values), -1)[kept]
    summed = np.zeros((count, flat.shape[1]))  # add.at gathers along the first axis
    np.add.at(summed, cluster[kept], flat)
    counts = np.maximum(np.bincount(cluster[kept], minlength=count), 1)
    return (summed / counts[:, None]).reshape((count, *values.shape[1:]))
