"""Eyelashes for the fitted head (issue 26): ICT's own lash cards, drawn through a strand alpha.

ICT-FaceKit models the lashes as twelve cards (a 19 x 6 grid of vertices each, three layers
along each lid), moved by the blendshapes' own vertex deltas: they close with eyeBlink and
rise with eyeWide as the lids do. Without ICT's lash texture, drawn opaque, they read as black
bands; here each card gets strands of its own in one RGBA texture over the cards' uv (ICT puts
them in tile u = 6..7), tapering from the lid to their tips, which the trimming shader cuts
out as it cuts the hair. The cards stay a mesh (kind "mesh", as ICT's teeth do): they are
strips of a few quads across and their vertex deltas are ICT's, which no refit would
improve. A card is two-sided (each triangle twice, once each way round), so culling keeps
the side that faces the camera.
"""

from __future__ import annotations

import itertools

import numpy as np
from PIL import Image, ImageDraw, ImageFilter

from mimika.plugins.nurbs.model import Part

LASH = (0.06, 0.045, 0.04)
"""Lashes are darker than most hair: one colour for every identity."""
TEXTURE = 512
UPPER = (45, (0.7, 1.0), 2.4)
LOWER = (14, (0.35, 0.7), 1.6)
"""Per card (three layers along each lid): strands, their reach as shares of the card, and
their width at the root in texels (a texel is about 0.12 mm of lid); the lower lashes are
fewer, shorter and finer, as a person's are."""
CORNER_REACH = 0.35
"""A strand's reach at a card's ends, as a share of its reach mid-card."""
TIP_WIDTH_PX = 0.8
CARD_ROWS = 6
"""ICT's cards are 19 x 6 vertices: 6 rows from the lid to the tips, 19 columns along it."""
COLUMN_STEP = 2
"""Every other column of a card is drawn (10 of 19)."""
MATERIAL = "M_EyeLashes"


def _cards(ict, polys: np.ndarray, local: dict[int, int]) -> list[np.ndarray]:
    """The cards: the local vertex indices of each connected set of quads."""
    parent = list(range(len(local)))

    def root(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for i in polys:
        corners = [local[int(v)] for v in ict.polygons_v[i]]
        for c in corners[1:]:
            parent[root(c)] = root(corners[0])
    groups: dict[int, list[int]] = {}
    for k in range(len(local)):
        groups.setdefault(root(k), []).append(k)
    return [np.array(g) for g in groups.values()]


def strand_texture(
    cards: list[np.ndarray], uv: np.ndarray, roots_low: list[bool], upper: list[bool], seed: int = 5
) -> np.ndarray:
    """RGBA (rows v from 1 down to 0): per card, strands from its root edge (the lid's side)
    to uneven tips, curving a little and thinning; alpha 255 on a strand, 0 between."""
    rng = np.random.default_rng(seed)
    size = TEXTURE
    scale = 4  # drawn 4x larger, then reduced: smooth strand edges for the mip levels
    alpha = Image.new("L", (size * scale, size * scale), 0)
    draw = ImageDraw.Draw(alpha)
    for card, low, on_top in zip(cards, roots_low, upper, strict=True):
        (u0, v0), (u1, v1) = uv[card].min(0), uv[card].max(0)
        strands, (shortest, longest), root_width = UPPER if on_top else LOWER
        for _ in range(strands):
            along = rng.uniform(0.01, 0.99)
            u = u0 + along * (u1 - u0)
            # shorter towards the card's ends: at the lid's corners a card runs on past the
            # eye, and lashes of full length there splayed out as loose wisps
            reach = rng.uniform(shortest, longest) * (
                CORNER_REACH + (1 - CORNER_REACH) * np.sin(np.pi * along) ** 0.5
            )
            bend = rng.normal(0.0, 0.015)
            points = []
            steps = 8
            for s in range(steps + 1):
                t = s / steps * reach
                v = v0 + t * (v1 - v0) if low else v1 - t * (v1 - v0)
                x = (u + bend * t * t) * size * scale
                y = (1.0 - v) * size * scale
                points.append((x, y, root_width + (TIP_WIDTH_PX - root_width) * s / steps))
            for (xa, ya, wa), (xb, yb, _) in itertools.pairwise(points):
                draw.line([(xa, ya), (xb, yb)], fill=255, width=max(1, round(wa * scale)))
    reduced = alpha.filter(ImageFilter.GaussianBlur(scale * 0.3)).resize((size, size), Image.LANCZOS)
    a = np.asarray(reduced, np.float64) / 255.0
    a = np.where(a > 0.35, 255, 0).astype(np.uint8)  # a trimming mask: kept or not
    rgb = np.empty((size, size, 3), np.uint8)
    rgb[:] = np.round(np.asarray(LASH) * 255).astype(np.uint8)
    return np.dstack([rgb, a])


def _grid(card: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """A card's vertices as its (rows, columns) grid in uv: rows along v, columns along u."""
    rows = card[np.argsort(uv[card, 1], kind="stable")].reshape(CARD_ROWS, -1)
    return np.array([row[np.argsort(uv[row, 0], kind="stable")] for row in rows])


def lash_part(ict, eye_centres: np.ndarray) -> tuple[Part, np.ndarray]:
    """ICT's lash cards as a textured, two-sided mesh part; returns it and its ICT vertices.
    `eye_centres` (2, 3): the eyeballs' centres, to tell each card's root from its tips."""
    from tools.ict_model import vertex_normals

    polys = ict.material_polygons(MATERIAL)
    vertices = np.unique(np.concatenate([ict.polygons_v[i] for i in polys]))
    local = {int(g): k for k, g in enumerate(vertices)}
    uv = np.zeros((len(vertices), 2))
    for i in polys:
        for c, t in zip(ict.polygons_v[i], ict.polygons_uv[i], strict=True):
            uv[local[int(c)]] = ict.uv[t] - np.floor(ict.uv[t])  # ICT's tile 6..7 -> 0..1
    points = ict.neutral[vertices]
    cards = _cards(ict, polys, local)
    roots_low, upper = [], []
    for card in cards:
        centre = eye_centres[np.argmin(np.linalg.norm(eye_centres - points[card].mean(0), axis=1))]
        distance = np.linalg.norm(points[card] - centre, axis=1)
        roots_low.append(bool(np.corrcoef(uv[card, 1], distance)[0, 1] > 0))  # farther from the eye: the tips
        upper.append(bool(points[card, 1].mean() > centre[1] - 0.003))
    texture = strand_texture(cards, uv, roots_low, upper)
    # every other column along the lid: a card bends little between them, and on a software
    # rasterizer the lashes cost their triangles (half as many: 1.3 -> 0.7 ms a portrait frame)
    grids = [_grid(card, uv)[:, ::COLUMN_STEP] for card in cards]
    kept = np.unique(np.concatenate([g.ravel() for g in grids]))
    renumber = np.full(len(vertices), -1)
    renumber[kept] = np.arange(len(kept))
    tris = []
    for g in grids:
        g = renumber[g]
        for r in range(g.shape[0] - 1):
            for c in range(g.shape[1] - 1):
                a, b, d, e = g[r, c], g[r, c + 1], g[r + 1, c + 1], g[r + 1, c]
                tris += [[a, b, d], [a, d, e]]
    tris = np.array(tris, np.int64)
    points, uv = points[kept], uv[kept]
    normals = vertex_normals(points, tris)
    both = np.concatenate([tris, tris[:, ::-1]])
    part = Part(
        "lashes", "mesh", points[:, None, :], np.ones((len(points), 1)), np.zeros(0), np.zeros(0), 1, 1,
        color=LASH, specular=0.05, shininess=12.0, params={"occludes": False, "strands": True, "cards": True},
        arrays={"triangles": both.astype(np.int32), "normals": normals.astype(np.float32),
                "uv": uv.astype(np.float32)},
    )  # fmt: skip
    part.texture = texture
    return part, vertices[kept]
