"""Assemble the fitted ICT head (tools/fit_head.py) into a HeadModel: skin, eyes, meshes, targets.

Parts, in drawing order: the three fitted skin surfaces (face of kind "head", scalp
and mouth of kind "skin", each with an RGBA texture whose alpha is the trimming
mask), the eyeballs (exact rational spheres placed and sized from ICT's scleras),
and ICT's own meshes of teeth, of gums with tongue and of lash cards (kind "mesh", moved by
the blendshapes' own vertex deltas, so the lower teeth follow jawOpen exactly and the lashes
close with the lids). The lash cards are drawn through a strand alpha (tools/lashes.py);
a dark line painted along the lid margins is their roots' shadow.
"""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageFilter

from mimika.plugins.nurbs.fitting import evaluate
from mimika.plugins.nurbs.model import HeadModel, Part, Target
from mimika.plugins.nurbs.primitives import SPHERE_KNOTS, sphere_net
from tools.authoring.authoring import paint_texture, smoothstep
from tools.bust import COLLAR_TOP, bust_part
from tools.cover_trim import covered
from tools.hair import brow_mask, hair_parts
from tools.lashes import lash_part
from tools.mouth_trim import close_mouth_opening
from tools.skin_albedo import OUTER_LIP, SKIN, face_albedo
from tools.tongue import tongue_targets

MOUTH_INSIDE = np.array([0.42, 0.16, 0.15])
MOUTH_DARK_FROM_M, MOUTH_DARK_AT_M = 0.008, 0.045
"""Depths behind the lips' front over which the mouth's lining darkens."""
TOOTH = np.array([0.93, 0.91, 0.85])
GUMS = np.array([0.60, 0.28, 0.29])
LASH = np.array([0.08, 0.06, 0.05])
NOSTRIL = np.array([0.16, 0.08, 0.07])
NOSTRIL_DEEP = NOSTRIL * 0.7
NOSTRIL_BOX = (0.38, 0.50, 0.62, 0.61)
"""(u0, v0, u1, v1) of the face chart holding both nostrils."""
SCLERA, IRIS, PUPIL = np.array([0.94, 0.93, 0.9]), np.array([0.30, 0.42, 0.55]), np.array([0.03, 0.03, 0.03])
IRIS_RADIUS = 0.006
SKULL_FROM_Y = 0.03
"""The skin above this height is the skull the hair's shells are centred on."""
COVERED_BY = {"scalp": "face"}
"""A skin part trimmed where it stands out in front of (or crosses) another's kept surface
(tools/cover_trim.py); the other is built first."""
COVER_GRID = 512
"""The grid the covering face is sampled on: texels of about 0.5 mm, finer than the scalp's."""
NECK_CUT = -0.165
"""y below which the skin is cut away: ICT's neck ends in ragged chart edges at the shoulders,
and between -0.19 and -0.16 the face and back-of-head charts zigzag into each other over the
collarbones (both fitted apart, their shading differed there: light spikes at -0.19)."""
NECK_RAMP = 0.003
"""Metres over which the trimming alpha falls from 1/2 to 0 below the cut (smooth_alpha)."""
NECK_AO_V = (0.2, 0.3)
"""The face chart's baked occlusion fades out from v = 0.3 (below the chin) to 0.2 (the neck)."""
TESSELLATION = {"face": 1.4, "scalp": 0.8, "mouth": 0.3}
"""Vertices per side of each skin part, times the animator's `tessellation`. The scalp is flat
but holds thin strips between the face chart's edges (below the earlobes, over the throat):
at 0.45 its triangles were a centimetre wide there and the strips showed as slits."""
MESH_MOVES_M = {"lashes": 1e-4}
"""A mesh vertex moved less than this by a target is not moved by it (the lashes: a tenth of a
millimetre, a quarter of a portrait's pixel; a threshold of 0.01 mm had cost the page's
model 170 kB of lash deltas)."""
MESHES = (
    ("teeth", "M_Teeth", TOOTH, 0.35, 40.0),
    ("gums", "M_GumsTongue", GUMS, 0.25, 24.0),
)
CAVITY_M = (0.010, 0.025)
"""Depth behind the lips' front over which the teeth, gums and tongue go from open (the
incisors' faces) to enclosed (the molars): their own occlusion (PartTopology.occlusion). The
renderer's bake sees them inside a mouth shut, every tooth enclosed alike, so the side teeth
showed as bright as the front ones, white wedges in the corners of a mouth half open."""


def mouth_depth_occlusion(points: np.ndarray, lip_front_z: float) -> np.ndarray:
    """(N,) float32 occlusion of mouth meshes' vertices from their depth behind the lips."""
    return (0.75 * smoothstep(*CAVITY_M, lip_front_z - points[:, 2])).astype(np.float32)


def mouth_colour(lip_front_z: float):
    """The mouth's lining, darker the deeper it lies behind the lips (light reaches little of
    it; the occlusion baked with the mouth shut cannot tell depths apart)."""

    def colour(points: np.ndarray, normals: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        depth = smoothstep(MOUTH_DARK_FROM_M, MOUTH_DARK_AT_M, lip_front_z - points[..., 2])
        return MOUTH_INSIDE * (1.0 - 0.65 * depth[..., None])

    return colour


def hair_on(skin: list[Part], count: int) -> list[Part]:
    """tools/hair.py's styles over the neutral skin, each control point moved by an identity
    as the skin's nearest control point is (so a larger skull does not come through)."""
    cloud = np.concatenate(
        [part.surface().tessellate(256, 256).points[kept_texels(part, 256)] for part in skin]
    )
    styles = hair_parts(cloud, skull_centre(cloud))
    nets = np.concatenate([p.control.reshape(-1, 3) for p in skin])
    if not count:
        return styles
    shapes = np.concatenate([np.asarray(p.arrays["identities"], np.float32) for p in skin], axis=1)
    for style in styles:
        flat = style.control.reshape(-1, 3)
        nearest = np.argmin(((flat[:, None] - nets[None]) ** 2).sum(-1), axis=1)
        style.arrays["identities"] = shapes[:, nearest].astype(np.float16)
    return styles


def kept_texels(part: Part, size: int) -> np.ndarray:
    """(size, size) [u, v] mask of where the part's trimming alpha keeps its surface."""
    alpha = np.asarray(Image.fromarray(part.texture[..., 3]).resize((size, size)))
    return np.transpose(alpha[::-1]) > 127


def neck_cloud(skin: list[Part], seeds: int = 24) -> np.ndarray:
    """The skin's points where the bust's collar rises round the neck, for the neutral face
    and for identities drawn by seed as the animator draws them (the collar clears them all)."""
    clouds = []
    for seed in [None, *range(seeds)]:
        for part in skin:
            shapes = part.arrays.get("identities")
            control = part.control
            if seed is not None and shapes is not None and len(shapes):
                c = np.random.default_rng(seed).standard_normal(len(shapes))
                control = control + np.tensordot(c, shapes.astype(np.float64), axes=1).reshape(control.shape)
            points = part.surface(control).tessellate(160, 160).points[kept_texels(part, 160)]
            clouds.append(points[(points[:, 1] > NECK_CUT) & (points[:, 1] < COLLAR_TOP[1] + 0.004)])
    return np.concatenate(clouds)


def sample_points(landmarks: np.ndarray) -> dict[str, list[float]]:
    """Named points of the neutral face where its colours are measured (tools/lip_contrast.py):
    the middle of each lip's vermilion and of each cheek, from ICT's landmarks."""
    points = {
        "upper lip": (landmarks[51] + landmarks[62]) / 2,
        "lower lip": (landmarks[57] + landmarks[66]) / 2,
        "left cheek": (landmarks[14] + landmarks[35]) / 2,
        "right cheek": (landmarks[2] + landmarks[31]) / 2,
    }
    return {name: [float(x) for x in p] for name, p in points.items()}


def skin_part(
    part, kind: str, colour, texture_size: int, mouth: np.ndarray | None = None, cover: Part | None = None
) -> Part:
    """A fitted chart as a Part, with an RGBA texture: alpha 0 where the mask trims. `mouth`, a
    point between the lips: the opening there is trimmed without notches (tools/mouth_trim.py).
    `cover`, a part built before it: trimmed where it stands out in front of (or crosses) that
    one's kept surface (tools/cover_trim.py)."""
    fit = part.fit
    n, m = fit.grid.shape
    result = Part(
        part.name,
        kind,
        fit.net.copy(),
        np.ones((n, m)),
        fit.grid.knots_u,
        fit.grid.knots_v,
        3,
        3,
        color=tuple(SKIN),
        specular=0.15,
        shininess=20.0,
        params={"tessellation": TESSELLATION[part.name], "skin_tone": part.name != "mouth"},
    )
    rgb = paint_texture(result, texture_size, colour)
    tess = result.surface().tessellate(texture_size, texture_size)
    points = np.transpose(tess.points, (1, 0, 2))[::-1]  # in the texture's layout: rows from v = 1
    heights = points[..., 1]
    kept = _resize_mask(part.mask, texture_size)
    if mouth is not None:
        kept = close_mouth_opening(kept, points, mouth)
    if cover is not None:
        kept &= ~standing_out(kept, points, cover)
    alpha = kept & (heights > NECK_CUT - NECK_RAMP)
    if part.name == "face":  # the scalp's chart edges (cut around the ears) would read as cavities
        ao = cavity_occlusion(tess.points, tess.normals)
        # none on the neck: the chart's ragged edges there read as cavities (dark stripes)
        v = 1.0 - (np.arange(texture_size) + 0.5) / texture_size
        ao = 1.0 - (1.0 - ao) * smoothstep(NECK_AO_V[0], NECK_AO_V[1], v)[:, None]
        rgb = (rgb * ao[..., None]).astype(np.uint8)
    if part.name == "face":
        rgb = _lash_lines(rgb, alpha)
        rgb = _dark_nostrils(rgb, off_scan(part.chart, fit, texture_size, NOSTRIL_BOX))
    result.texture = np.dstack([rgb, smooth_alpha(kept, heights)])
    if part.name == "face":
        result.arrays["brows"] = brow_mask(texture_size)
    return result


def smooth_alpha(kept: np.ndarray, heights: np.ndarray) -> np.ndarray:
    """The trimming alpha as a smooth field whose 1/2 level is the cut: the shader reads it
    bilinearly and discards below 1/2, so edges are smooth curves, not texel stairs. Openings
    are the mask blurred by about a texel; the neck is cut where the skin's height (texel
    centres, neutral) crosses NECK_CUT, a ramp of NECK_RAMP each way."""
    blurred = Image.fromarray(kept.astype(np.uint8) * 255).filter(ImageFilter.GaussianBlur(0.8))
    opening = np.asarray(blurred) / 255.0
    neck = np.clip(0.5 + 0.5 * (heights - NECK_CUT) / NECK_RAMP, 0.0, 1.0)
    return np.round(255 * np.minimum(opening, neck)).astype(np.uint8)


def _lash_lines(rgb: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """Dark lid margins round the eye openings, darkest above them (the lashes' line): ICT's
    lash cards need an alpha texture, drawn opaque they read as thick black bands."""
    size = alpha.shape[0]
    v, u = np.mgrid[0:size, 0:size]
    u, v = (u + 0.5) / size, 1.0 - (v + 0.5) / size
    hole = ~alpha & (np.abs(v - 0.72) < 0.05) & (np.abs(np.abs(u - 0.5) - 0.15) < 0.1)
    near = np.asarray(
        Image.fromarray((hole * 255).astype(np.uint8)).filter(ImageFilter.GaussianBlur(size / 300))
    )
    rows = np.nonzero(hole.any(axis=1))[0]
    centre_v = 1.0 - (rows.mean() + 0.5) / size if rows.size else 0.72
    strength = np.clip(near / 255.0 * 3.0, 0, 1) * np.where(v > centre_v, 0.85, 0.35)
    # the nostrils: where the fit was trimmed inside them, shade the rim dark as a cavity
    nostril = ~alpha & (np.abs(v - 0.55) < 0.04) & (np.abs(u - 0.5) < 0.09)
    blur = Image.fromarray((nostril * 255).astype(np.uint8)).filter(ImageFilter.GaussianBlur(size / 200))
    strength = np.maximum(strength, np.clip(np.asarray(blur) / 255.0 * 2.5, 0, 1) * 0.8)
    return (rgb * (1 - strength[..., None]) + 255 * NOSTRIL * strength[..., None]).astype(np.uint8)


def off_scan(chart, fit, size: int, box: tuple[float, float, float, float]) -> np.ndarray:
    """(size, size) image (row 0 at v = 1): how far (metres) the fitted surface lies from the
    scan at the same (u, v), inside `box` (u0, v0, u1, v1); 0 outside it and off the chart.

    The scan's point is its polygon's, interpolated (barycentric): where the surface could not
    follow a tight curl (inside the nostrils) it leaves the scan by up to 10 mm, as flaps."""
    u0, v0, u1, v1 = box
    c0, c1 = int(u0 * size), int(np.ceil(u1 * size))
    r0, r1 = int((1.0 - v1) * size), int(np.ceil((1.0 - v0) * size))
    scan = np.full((r1 - r0, c1 - c0, 3), np.nan)
    for poly in chart.polygons:
        for k in range(1, len(poly) - 1):
            tri = [poly[0], poly[k], poly[k + 1]]
            _raster_triangle(scan, chart.uv[tri] * size, chart.points[tri], (r0, c0), size)
    rows, cols = np.mgrid[r0:r1, c0:c1]
    u, v = (cols.ravel() + 0.5) / size, 1.0 - (rows.ravel() + 0.5) / size
    surface = evaluate(fit.grid, fit.net, u, v)[0].reshape(scan.shape)
    out = np.zeros((size, size))
    out[r0:r1, c0:c1] = np.nan_to_num(np.linalg.norm(surface - scan, axis=2), nan=0.0)
    return out


def _raster_triangle(
    image: np.ndarray, uv: np.ndarray, points: np.ndarray, origin: tuple[int, int], size: int
) -> None:
    """Write the triangle's points, interpolated, into the texels whose centres it covers."""
    x = uv[:, 0] - 0.5 - origin[1]
    y = (size - uv[:, 1]) - 0.5 - origin[0]
    h, w = image.shape[:2]
    xa, xb = max(int(np.floor(x.min())), 0), min(int(np.ceil(x.max())), w - 1)
    ya, yb = max(int(np.floor(y.min())), 0), min(int(np.ceil(y.max())), h - 1)
    if xa > xb or ya > yb:
        return
    frame = np.array([[x[1] - x[0], x[2] - x[0]], [y[1] - y[0], y[2] - y[0]]])
    if abs(np.linalg.det(frame)) < 1e-12:
        return
    xs, ys = np.meshgrid(np.arange(xa, xb + 1), np.arange(ya, yb + 1))
    xs, ys = xs.ravel(), ys.ravel()
    l1, l2 = np.linalg.solve(frame, np.stack([xs - x[0], ys - y[0]]))
    bary = np.stack([1.0 - l1 - l2, l1, l2])
    inside = (bary >= -1e-6).all(axis=0)
    image[ys[inside], xs[inside]] = bary[:, inside].T @ points


def _dark_nostrils(rgb: np.ndarray, off: np.ndarray) -> np.ndarray:
    """Paint dark where the surface leaves the scan inside the nostrils (from 0.8 mm, full at 2): the
    flaps that the fit leaves there then read as the openings' shadow, not as pale skin."""
    weight = np.clip((off - 0.8e-3) / 1.2e-3, 0.0, 1.0)
    size = rgb.shape[0]
    blurred = Image.fromarray((weight * 255).astype(np.uint8)).filter(ImageFilter.GaussianBlur(size / 340))
    weight = np.asarray(blurred)[..., None] / 255.0
    return (rgb * (1.0 - weight) + 255 * NOSTRIL_DEEP * weight).astype(np.uint8)


def _box_blur(a: np.ndarray, radius: int, axis: int) -> np.ndarray:
    """Mean over 2 * radius + 1 neighbours along `axis` (edges clamped), by cumulative sums."""
    pad = [(0, 0)] * a.ndim
    pad[axis] = (radius + 1, radius)
    c = np.cumsum(np.pad(a, pad, mode="edge"), axis=axis)
    n = a.shape[axis]
    upper = np.take(c, np.arange(2 * radius + 1, 2 * radius + 1 + n), axis=axis)
    lower = np.take(c, np.arange(n), axis=axis)
    return (upper - lower) / (2 * radius + 1)


def cavity_occlusion(
    points: np.ndarray, normals: np.ndarray, radius: int = 10, depth: float = 0.0015
) -> np.ndarray:
    """Ambient occlusion baked from the fitted geometry, (H, W) in image layout: a point lying
    below the blurred surface around it (along its normal) is in a cavity (nostrils, lip
    corners, eye sockets, behind the ears) and gets darker, down to 55%."""
    smooth = points
    for _ in range(3):  # three box blurs: about a Gaussian
        smooth = _box_blur(_box_blur(smooth, radius, 0), radius, 1)
    cavity = np.einsum("uvc,uvc->uv", smooth - points, normals)
    ao = np.clip(1.0 - 0.45 * np.clip(cavity / depth, 0.0, 1.0), 0.55, 1.0)
    return np.transpose(ao)[::-1]


def _resize_mask(mask: np.ndarray, size: int) -> np.ndarray:
    step = mask.shape[0] / size
    idx = (np.arange(size) * step + step / 2).astype(int)
    return mask[np.ix_(idx, idx)]


def standing_out(kept: np.ndarray, points: np.ndarray, cover: Part) -> np.ndarray:
    """The texels of `kept` (`points`, its surface at each texel) that stand out in front of
    (or cross) the kept surface of `cover`, sampled on COVER_GRID (tools/cover_trim.py)."""
    over, cover_kept = cover.surface().tessellate(COVER_GRID, COVER_GRID), kept_texels(cover, COVER_GRID)
    centre = skull_centre(np.concatenate([points[kept], over.points[cover_kept]]))
    return covered(kept, points, cover_kept, over.points, over.normals, centre)


def skull_centre(cloud: np.ndarray) -> np.ndarray:
    """The centre of a sphere fitted to the skin's points above SKULL_FROM_Y: the crown's."""
    return fit_sphere(cloud[cloud[:, 1] > SKULL_FROM_Y])[0]


def fit_sphere(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares sphere: |p|^2 = 2 c.p + (r^2 - |c|^2) is linear in c and that constant."""
    a = np.c_[2 * points, np.ones(len(points))]
    x = np.linalg.lstsq(a, np.sum(points**2, axis=1), rcond=None)[0]
    centre = x[:3]
    return centre, float(np.sqrt(x[3] + centre @ centre))


def eye_parts(ict) -> list[Part]:
    """Eyeballs as exact rational spheres fitted to ICT's scleras (their centres and radii);
    ICT's iris is a textured inner sphere, so the iris is painted at a human 6 mm radius."""
    parts = []
    for side in ("Left", "Right"):
        centre, radius = fit_sphere(ict.neutral[ict.material_vertices(f"M_Sclera{side}")])
        iris_angle = float(np.degrees(np.arcsin(IRIS_RADIUS / radius)))
        net, w = sphere_net(centre, radius)
        eye = Part(
            f"eye_{side.lower()}", "eye", net, w, *SPHERE_KNOTS, 2, 2, color=tuple(SCLERA), specular=0.6,
            shininess=80.0, params={"centre": centre.tolist(), "radius": radius, "iris_degrees": iris_angle},
        )  # fmt: skip
        eye.texture = paint_texture(eye, 128, _eye_colour(centre, iris_angle))
        parts.append(eye)
    return parts


def _eye_colour(centre: np.ndarray, iris_angle: float):
    pupil_angle = 0.36 * iris_angle

    def colour(points: np.ndarray, normals: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        d = points - centre
        angle = np.degrees(np.arccos(np.clip(d[..., 2] / np.linalg.norm(d, axis=-1), -1, 1)))
        iris = smoothstep(iris_angle + 1.0, iris_angle - 1.0, angle)
        pupil = smoothstep(pupil_angle + 0.8, pupil_angle - 0.8, angle)
        ring = np.exp(-(((angle - iris_angle + 0.5) / 1.5) ** 2)) * 0.5
        rays = 1.0 + 0.12 * np.sin(np.arctan2(d[..., 1], d[..., 0]) * 40.0)
        tone = IRIS * (1 - 0.6 * ring[..., None]) * rays[..., None]
        rgb = SCLERA * (1 - iris[..., None]) + tone * iris[..., None]
        return rgb * (1 - pupil[..., None]) + PUPIL * pupil[..., None]

    return colour


def mesh_part(
    ict, name: str, material: str, color: np.ndarray, specular: float, shininess: float
) -> tuple[Part, np.ndarray]:
    """One ICT material as a triangle mesh part; returns it and its ICT vertex indices."""
    polys = ict.material_polygons(material)
    vertices = np.unique(np.concatenate([ict.polygons_v[i] for i in polys]))
    local = {int(g): k for k, g in enumerate(vertices)}
    tris = []
    for i in polys:
        c = [local[int(g)] for g in ict.polygons_v[i]]
        tris.extend([c[0], c[k], c[k + 1]] for k in range(1, len(c) - 1))
    tris = np.array(tris, np.int64)
    pts = ict.neutral[vertices]
    normals = vertex_normals(pts, tris)
    part = Part(
        name, "mesh", pts[:, None, :], np.ones((len(pts), 1)), np.zeros(0), np.zeros(0), 1, 1,
        color=tuple(color), specular=specular, shininess=shininess,
        arrays={"triangles": tris.astype(np.int32), "normals": normals.astype(np.float32)},
    )  # fmt: skip
    return part, vertices


def vertex_normals(points: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals, oriented outward from the mesh's centre on average."""
    face = np.cross(points[tris[:, 1]] - points[tris[:, 0]], points[tris[:, 2]] - points[tris[:, 0]])
    normals = np.zeros_like(points)
    for k in range(3):
        np.add.at(normals, tris[:, k], face)
    return normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)


def build_model(ict, skin, targets: dict, identities: list[np.ndarray] | None = None) -> HeadModel:
    kinds = {"face": "head", "scalp": "skin", "mouth": "skin"}
    lip_front = float(ict.landmarks[OUTER_LIP, 2].max())  # the mouth's lining and meshes darken behind it
    colours = {
        "face": face_albedo(ict.landmarks),  # the brows are a mask beside it (tools/hair.py)
        "scalp": lambda p, n, u, v: np.broadcast_to(SKIN, p.shape),
        "mouth": mouth_colour(lip_front),
    }
    sizes = {"face": 1024, "scalp": 256, "mouth": 128}
    mouth = (ict.landmarks[62] + ict.landmarks[66]) / 2  # between the inner lips' middles
    built: dict[str, Part] = {}
    for s in skin:  # the face before the scalp it covers
        assert s.name not in built, f"two skin charts named {s.name}"
        cover = built.get(COVERED_BY.get(s.name, ""))
        assert cover is not None or s.name not in COVERED_BY, f"{s.name} before {COVERED_BY[s.name]}"
        built[s.name] = skin_part(
            s, kinds[s.name], colours[s.name], sizes[s.name], mouth if s.name == "face" else None, cover
        )
    parts = list(built.values())
    count = 0 if identities is None else len(identities[0])
    for part, ids in zip(parts, identities or [], strict=False):
        part.arrays["identities"] = ids
    eyes = eye_parts(ict)
    for eye, side in zip(eyes, ("Left", "Right"), strict=True):
        sclera = ict.material_vertices(f"M_Sclera{side}")
        eye.arrays["identities"] = ict.identities[:count, sclera].mean(axis=1).astype(np.float32)
    parts += eyes
    skin_parts = [p for p in parts[: len(skin)] if p.params.get("skin_tone")]  # face and scalp
    parts += hair_on(skin_parts, count)
    parts.append(bust_part(neck_cloud(skin_parts)))
    meshes = {}
    for name, material, color, spec, shine in MESHES:
        part, vertices = mesh_part(ict, name, material, color, spec, shine)
        part.arrays["occlusion"] = mouth_depth_occlusion(part.control[:, 0, :], lip_front)
        part.arrays["identities"] = ict.identities[:count, vertices].astype(np.float16)
        parts.append(part)
        meshes[name] = vertices
    lashes, vertices = lash_part(ict, np.array([eye.params["centre"] for eye in eyes]))
    lashes.arrays["identities"] = ict.identities[:count, vertices].astype(np.float16)
    parts.append(lashes)
    meshes["lashes"] = vertices
    offsets = np.cumsum([0] + [s.fit.net.shape[0] * s.fit.net.shape[1] for s in skin])
    model_targets = {}
    for e, name in enumerate(ict.expression_names):
        index = np.concatenate([idx + off for (idx, _, _), off in zip(targets[name], offsets, strict=False)])
        delta = np.concatenate([d for _, d, _ in targets[name]]).astype(np.float32)
        t = Target(name, "arkit", index.astype(np.int64), delta)
        for mesh_name, vertices in meshes.items():
            d = ict.expressions[e][vertices]
            moved = np.flatnonzero(np.linalg.norm(d, axis=1) > MESH_MOVES_M.get(mesh_name, 1e-5))
            t.meshes[mesh_name] = (moved, d[moved].astype(np.float32))
        model_targets[name] = t
    for t in tongue_targets(ict, meshes["gums"], meshes["teeth"]):  # ICT has no tongue shapes
        model_targets[t.name] = t
    info = {
        "rig": "arkit",
        "skin": [s.name for s in skin],
        "source": "ICT Face Model (USC ICT, MIT licence), fitted by tools/fit_head.py",
        "offset": ict.offset.tolist(),
        "identities": count,
        "fit_mm": {s.name: float(np.sqrt(np.mean(s.error**2)) * 1000) for s in skin},
        "welds": [["face", "scalp"]],
        "samples": sample_points(ict.landmarks),
        "skin_rgb": [float(c) for c in SKIN],
        "hair": "short",
    }
    return HeadModel("ict", parts, model_targets, {}, info)
