"""The fitted face's skin colour, painted from where things are on the scan rather than from a
photo: the lips' vermilion inside a smooth curve through ICT's own outer-lip landmarks
(Multi-PIE 68, points 48-59), its pale border, and the variation a face has (redder cheeks
and nose, paler under the jaw).

Everything is placed in the model's frame (metres), so it follows the fit, whatever the chart's
(u, v) does round the mouth; tools/ict_model.py paints it into the face texture.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from tools.authoring.authoring import smoothstep

SKIN = np.array([0.86, 0.66, 0.56])
VERMILION = np.array([0.70, 0.36, 0.37])
INNER_LIP = np.array([0.62, 0.28, 0.30])
"""The wet inner lip, where the lips curl into the mouth: deeper red."""
FLUSH = np.array([0.84, 0.53, 0.50])
"""The colour the cheeks and the nose tip lean toward."""
OUTER_LIP = list(range(48, 60))
"""The Multi-PIE 68 points of the vermilion border, corner to corner round the mouth."""
BORDER_M = 0.0012
"""Width of the pale roll of skin just outside the vermilion border."""
FEATHER_M = 0.0006
"""Half-width of the soft edge between lip and skin."""


def catmull_rom(points: np.ndarray, samples: int) -> np.ndarray:
    """A centripetal Catmull-Rom curve through `points` (K, 3), `samples` points a span, both
    ends kept: smooth through every point, no loops or overshoot where points bunch."""
    ends = (2 * points[:1] - points[1:2], 2 * points[-1:] - points[-2:-1])
    p = np.concatenate([ends[0], points, ends[1]])
    spans = []
    for i in range(1, len(p) - 2):
        p0, p1, p2, p3 = p[i - 1 : i + 3]
        t1 = np.linalg.norm(p1 - p0) ** 0.5
        t2 = t1 + np.linalg.norm(p2 - p1) ** 0.5
        t3 = t2 + np.linalg.norm(p3 - p2) ** 0.5
        t = np.linspace(t1, t2, samples, endpoint=False)[:, None]
        a1 = ((t1 - t) * p0 + t * p1) / t1
        a2 = ((t2 - t) * p1 + (t - t1) * p2) / (t2 - t1)
        a3 = ((t3 - t) * p2 + (t - t2) * p3) / (t3 - t2)
        b1 = ((t2 - t) * a1 + t * a2) / t2
        b2 = ((t3 - t) * a2 + (t - t1) * a3) / (t3 - t1)
        spans.append(((t2 - t) * b1 + (t - t1) * b2) / (t2 - t1))
    return np.concatenate([*spans, points[-1:]])


def lip_outline(landmarks: np.ndarray, samples: int = 8) -> np.ndarray:
    """The vermilion border as a closed polygon (K, 3): ICT's twelve outer-lip landmarks
    joined by straight edges showed as corners round a mouth seen close, so each lip is a
    smooth curve through its own, corner to corner, and the corners stay sharp."""
    points = landmarks[OUTER_LIP]
    upper = points[:7]  # 48 .. 54: the left corner over the Cupid's bow to the right one
    lower = np.concatenate([points[6:], points[:1]])  # 54 .. 59 and back to 48
    return np.concatenate([catmull_rom(upper, samples)[:-1], catmull_rom(lower, samples)[:-1]])


def outline_distance(points: np.ndarray, outline: np.ndarray, chunk: int = 20_000) -> np.ndarray:
    """Signed distance (metres, negative inside) in the front view (x, y) from each point to
    the closed polygon `outline` (K, 3); points in chunks, to bound the (points, K) arrays."""
    p = points[..., :2].reshape(-1, 2)
    a = outline[:, :2]
    b = np.roll(a, -1, axis=0)
    edge = b - a
    flat = edge[:, 1] == 0
    signed = np.empty(len(p))
    for start in range(0, len(p), chunk):
        q = p[start : start + chunk]
        t = np.clip(((q[:, None] - a) * edge).sum(-1) / (edge**2).sum(-1), 0.0, 1.0)
        nearest = a + t[..., None] * edge
        distance = np.linalg.norm(q[:, None] - nearest, axis=-1).min(axis=1)
        # even-odd rule: a point is inside where a ray toward +x crosses the outline an odd number of times
        crosses = (a[:, 1] > q[:, 1, None]) != (b[:, 1] > q[:, 1, None])
        x_at = a[:, 0] + (q[:, 1, None] - a[:, 1]) * edge[:, 0] / np.where(flat, 1e-12, edge[:, 1])
        inside = (crosses & (q[:, 0, None] < x_at)).sum(axis=1) % 2 == 1
        signed[start : start + chunk] = np.where(inside, -distance, distance)
    return signed.reshape(points.shape[:-1])


def _near(points: np.ndarray, centre: np.ndarray, radius: float) -> np.ndarray:
    return np.exp(-((np.linalg.norm(points - centre, axis=-1) / radius) ** 2))


def face_albedo(
    landmarks: np.ndarray,
) -> Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
    """colour(points, normals, u, v) for tools/authoring's paint_texture, from the 68 landmarks
    (68, 3) of the neutral face in the model's frame."""
    outline = lip_outline(landmarks)
    lip_front = float(outline[:, 2].max())
    low, high = outline[:, :2].min(axis=0) - 0.005, outline[:, :2].max(axis=0) + 0.005
    cheeks = [(landmarks[2] + landmarks[31]) / 2, (landmarks[14] + landmarks[35]) / 2]
    nose_tip, chin = landmarks[30], landmarks[8]

    def colour(points: np.ndarray, normals: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        rgb = np.broadcast_to(SKIN, points.shape).copy()
        flush = 0.30 * sum(_near(points, c, 0.022) for c in cheeks) + 0.22 * _near(points, nose_tip, 0.012)
        rgb += (FLUSH - SKIN) * np.clip(flush, 0, 1)[..., None]
        under_jaw = smoothstep(-0.2, -0.6, normals[..., 1]) * smoothstep(
            chin[1], chin[1] - 0.01, points[..., 1]
        )
        rgb = rgb * (1 + 0.07 * under_jaw[..., None]) - 0.03 * under_jaw[..., None]
        near_mouth = (points[..., 2] > lip_front - 0.02) & np.all(
            (points[..., :2] > low) & (points[..., :2] < high), axis=-1
        )
        signed = np.ones(points.shape[:-1])  # far outside: plain skin
        signed[near_mouth] = outline_distance(points[near_mouth], outline)
        border = smoothstep(BORDER_M + FEATHER_M, FEATHER_M, signed) * smoothstep(
            -FEATHER_M, FEATHER_M, signed
        )
        rgb *= 1 + 0.06 * border[..., None]
        lip = smoothstep(FEATHER_M, -FEATHER_M, signed)
        depth = smoothstep(0.002, 0.008, lip_front - points[..., 2])  # curling into the mouth
        lip_rgb = VERMILION + (INNER_LIP - VERMILION) * depth[..., None]
        return np.clip(rgb + (lip_rgb - rgb) * lip[..., None], 0, 1)

    return colour
