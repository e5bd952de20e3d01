"""Ambient occlusion baked per vertex from the geometry, once per model, on the GPU.

The whole mesh (every part, trimmed openings left open) is drawn into a depth map from
each of `count` directions spread evenly over the sphere (orthographic, fitted round the
mesh); a vertex is lit from a direction when nothing in that map lies in front of it. Its
occlusion is 1 - the cosine-weighted share of the directions above its tangent plane from
which it is lit: 0 on open skin, up to about 0.9 deep in the nostrils and the mouth; then
smoothed along the surface (`smoothed`: each direction's map gives a vertex's neighbours
steps of a twentieth, which streaked the neck along long triangles). A posed
face reuses the occlusion of the pose it was baked from (the first frame a scene draws,
normally the neutral face: cavities move little with expression). A bake is kept by a
digest of the mesh, in the process and on disk (pipeline/cache.py), so a model bakes once
per machine (about 1 s on llvmpipe for the fitted head), not once per run.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence

import moderngl
import numpy as np

from mimika.pipeline.api import PartTopology, load_arrays, save_arrays

from . import shaders
from .camera import gl_bytes, look_at

DIRECTIONS = 40
MAP_SIDE = 256
SMOOTHING_ROUNDS = 8
SMOOTHING_REACH_M = 3e-3
SMOOTHING_STEP = 0.25
"""Each round moves a vertex's occlusion half way to its neighbours' mean along the
triangles' edges, an edge's pull weighed by exp(-(length / reach)^2 - (difference / step)^2).
Each direction lights a vertex or not by the one texel of its map that it falls in, so
near an occluder neighbours differ by steps of a twentieth; where the triangles are long
(the neck, merged by the adaptive tessellation, under the chin and the collar) the steps
read as streaks down it. The reach keeps the long edges out (averaged along them, the eye
sockets lost their shade) and the step a cavity's rim (the nostrils paled). What is left
above the collar is the occlusion's own steep rise drawn across long triangles."""
BAKE_VERSION = b"2"
"""Part of a bake's key: a change to what a bake gives for the same mesh bakes it again."""
BIAS_TEXELS = 1.5
"""How far behind the map's surface a vertex may lie and still count as lit, in texels,
divided by the cosine to the direction (a slanted surface's own depth varies within a texel)."""

_CACHE: dict[str, list[np.ndarray]] = {}
CACHE_KIND = "occlusion"

DEPTH_VERTEX = """
#version 330
uniform mat4 u_clip;
in vec3 in_position;
in vec2 in_uv;
out vec2 v_uv;
void main() {
    v_uv = in_uv;
    gl_Position = u_clip * vec4(in_position, 1.0);
}
"""


def sphere_directions(count: int) -> np.ndarray:
    """(count, 3) unit vectors spread evenly over the sphere (a Fibonacci lattice)."""
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    phi = k * math.pi * (3.0 - math.sqrt(5.0))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def parts_key(parts: Sequence[PartTopology], vertices: Sequence[np.ndarray]) -> str:
    """The bake's key for these parts in this pose: what casts the shadows, and where."""
    none = np.zeros((0, 3), np.uint32)
    return mesh_key([np.asarray(p.indices) if p.occludes else none for p in parts], vertices)


def mesh_key(indices: Sequence[np.ndarray], vertices: Sequence[np.ndarray]) -> str:
    """A digest of the mesh's triangles and positions (and of BAKE_VERSION): the same mesh
    bakes once per process."""
    digest = hashlib.blake2b(digest_size=16)
    digest.update(BAKE_VERSION)
    for tri, vert in zip(indices, vertices, strict=True):
        digest.update(np.ascontiguousarray(tri).tobytes())
        digest.update(np.ascontiguousarray(vert[:, :3]).tobytes())
    return digest.hexdigest()


def orthographic(radius: float) -> np.ndarray:
    """A cube of side 2 * radius in front of the eye, which stands `radius` from the centre."""
    proj = np.diag([1.0 / radius, 1.0 / radius, -1.0 / radius, 1.0])
    proj[2, 3] = -2.0  # view z from -radius (near, -1) to -3 * radius (far, +1)
    return proj


def bake(
    ctx: moderngl.Context,
    draws: Sequence[tuple[moderngl.Buffer, moderngl.Buffer, np.ndarray, np.ndarray, moderngl.Texture | None]],
    vertices: Sequence[np.ndarray],
    count: int = DIRECTIONS,
    side: int = MAP_SIDE,
) -> list[np.ndarray]:
    """Occlusion (N,) float32 for each part. `draws`: per part, its vertex buffer (holding
    `vertices`), uv buffer, the triangles drawn whole and those near a trimming cut, and
    its trimming texture (RGBA) or None. The maps are tiles of one depth atlas, read once,
    so the rasterizer threads draw one direction while the next is being set up."""
    points = [np.asarray(v[:, :3], np.float64) for v in vertices]
    normals = [np.asarray(v[:, 3:6], np.float64) for v in vertices]
    every = np.concatenate(points)
    centre = 0.5 * (every.min(axis=0) + every.max(axis=0))
    radius = float(np.linalg.norm(every - centre, axis=1).max()) * 1.02 + 1e-6
    program = ctx.program(vertex_shader=DEPTH_VERTEX, fragment_shader=shaders.DEPTH_FRAGMENT)
    columns = math.ceil(math.sqrt(count))
    rows = math.ceil(count / columns)
    depth = ctx.depth_renderbuffer((columns * side, rows * side))
    fbo = ctx.framebuffer(depth_attachment=depth)
    arrays: list[tuple[moderngl.VertexArray, bool, moderngl.Texture | None]] = []
    owned: list[moderngl.Buffer] = []
    for vbo, uv, whole, near_cut, texture in draws:
        for tri, trimmed in ((whole, False), (near_cut, texture is not None)):
            if not len(tri):
                continue
            ibo = ctx.buffer(np.ascontiguousarray(tri, dtype=np.uint32).tobytes())
            owned.append(ibo)
            vao = ctx.vertex_array(
                program,
                [(vbo, "3f 12x", "in_position"), (uv, "2f", "in_uv")],
                index_buffer=ibo,
                index_element_size=4,
            )
            arrays.append((vao, trimmed, texture))
    proj = orthographic(radius)
    views = []
    try:
        fbo.use()
        fbo.clear(depth=1.0)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.enable(moderngl.CULL_FACE)  # the nearest surface along a ray faces it (closed, CCW outside)
        ctx.front_face = "ccw"
        for k, direction in enumerate(sphere_directions(count)):
            up = np.array([0.0, 1.0, 0.0]) if abs(direction[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
            view = look_at(centre + 2.0 * radius * direction, centre, up)
            views.append(view)
            program["u_clip"].write(gl_bytes(proj @ view))  # type: ignore[union-attr]
            fbo.viewport = ((k % columns) * side, (k // columns) * side, side, side)
            for vao, trimmed, texture in arrays:
                if trimmed and texture is not None:
                    texture.use(0)
                program["u_trimmed"].value = trimmed  # type: ignore[union-attr]
                vao.render(moderngl.TRIANGLES)
        atlas = np.frombuffer(
            fbo.read(viewport=(0, 0, columns * side, rows * side), components=1, attachment=-1, dtype="f4"),
            np.float32,
        ).reshape(rows * side, columns * side)
    finally:
        for vao, _, _ in arrays:
            vao.release()
        for buffer in owned:
            buffer.release()
        fbo.release()
        depth.release()
        program.release()
    lit = [np.zeros(len(p)) for p in points]
    weight = [np.zeros(len(p)) for p in points]
    texel = 2.0 * radius / side
    for k, (direction, view) in enumerate(zip(sphere_directions(count), views, strict=True)):
        stored = atlas[(k // columns) * side : (k // columns + 1) * side, (k % columns) * side :][:, :side]
        clip = proj @ view
        for i, (p, n) in enumerate(zip(points, normals, strict=True)):
            cosine = n @ direction
            facing = cosine > 0.0
            if not facing.any():
                continue
            q = p[facing] @ clip[:3, :3].T + clip[:3, 3]
            col = np.clip(((q[:, 0] + 1.0) * 0.5 * side).astype(int), 0, side - 1)
            row = np.clip(((q[:, 1] + 1.0) * 0.5 * side).astype(int), 0, side - 1)
            own = (q[:, 2] + 1.0) * 0.5  # window depth, as the map stores it
            bias = BIAS_TEXELS * texel / np.maximum(cosine[facing], 0.25) / (2.0 * radius)
            seen = own <= stored[row, col] + bias
            lit[i][facing] += cosine[facing] * seen
            weight[i][facing] += cosine[facing]
    return [
        smoothed(1.0 - lit_k / np.maximum(w, 1e-9), p, np.concatenate([whole, near_cut])).astype(np.float32)
        for lit_k, w, p, (_, _, whole, near_cut, _) in zip(lit, weight, points, draws, strict=True)
    ]


def smoothed(
    values: np.ndarray,
    points: np.ndarray,
    triangles: np.ndarray,
    rounds: int = SMOOTHING_ROUNDS,
    reach: float = SMOOTHING_REACH_M,
    step: float = SMOOTHING_STEP,
) -> np.ndarray:
    """Per-vertex `values` moved `rounds` times half way to their neighbours' mean along the
    edges of `triangles` (T, 3), each edge's pull weakened by its length and by the difference
    across it (SMOOTHING_REACH_M, SMOOTHING_STEP): a far or very different neighbour does not
    pull; a vertex on no triangle keeps its value."""
    tri = np.asarray(triangles, np.int64).reshape(-1, 3)
    if not len(tri):
        return values
    start, end = tri.ravel(), np.roll(tri, -1, axis=1).ravel()
    n = len(values)
    near = np.exp(-((np.linalg.norm(points[start] - points[end], axis=1) / reach) ** 2))
    count = np.maximum(np.bincount(start, minlength=n) + np.bincount(end, minlength=n), 1)
    for _ in range(rounds):
        difference = values[end] - values[start]
        pull = near * np.exp(-((difference / step) ** 2)) * difference  # towards the edge's other end
        values = values + 0.5 * (np.bincount(start, pull, n) - np.bincount(end, pull, n)) / count
    return values


def own_or_baked(parts: Sequence[PartTopology], baked: Sequence[np.ndarray]) -> list[np.ndarray]:
    """Each part's own occlusion where it has one (PartTopology.occlusion), else the bake's."""
    return [
        baked_k if part.occlusion is None else np.asarray(part.occlusion, np.float32)
        for part, baked_k in zip(parts, baked, strict=True)
    ]


def cached(key: str) -> list[np.ndarray] | None:
    """A bake of this mesh from earlier in this process, or from the disk cache."""
    found = _CACHE.get(key)
    if found is None:
        arrays = load_arrays(CACHE_KIND, key)
        if arrays is None:
            return None
        try:
            found = [arrays[f"part{k}"] for k in range(len(arrays))]
        except KeyError:  # not one of ours: bake again
            return None
        _CACHE[key] = found
    return found


def remember(key: str, occlusion: list[np.ndarray]) -> None:
    """Keep a bake for this process and, where the cache folder is writable, for later runs."""
    _CACHE[key] = occlusion
    save_arrays(CACHE_KIND, key, {f"part{k}": values for k, values in enumerate(occlusion)})
