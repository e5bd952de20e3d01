"""Build the default head model (plugins/nurbs/models/head.npz) from a readable description.

The paper's way (PAPER.md section 1): the head is one NURBS surface made of vertical
curves. Each starts on the inner surface of the mouth, comes out over the lips,
follows the face and ends at the base of the neck; u runs closed around the mouth,
v from the mouth's inside to the neck. The steps:

1. SHAPE below describes the head as a smooth implicit solid (ellipsoids and
   capsules blended, with carved eye sockets and nostrils).
2. LIP_ROWS describe the lips as rings around the mouth, from inside to the lip border.
3. For each of many angles round the mouth, a curve runs over the lip rings, then
   over the solid (rays from a centre inside the head, walked along a straight
   line in a stereographic chart of directions) to the ring at the base of the neck.
4. The 34 x 22 = 748 control points are fitted to those curves by least squares
   (tools/authoring/curves.py does steps 3 and 4).
5. Eyes (exact rational spheres), eyelids, a dark mouth cavity, textures, regions
   and targets (VISEMES / EMOTIONS: recipes of named movements, see
   tools/authoring/authoring.py) are added and saved.

Run: .venv/bin/python tools/build_head.py [--out PATH]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mimika.plugins.nurbs.basis import clamped_uniform_knots  # noqa: E402
from mimika.plugins.nurbs.model import HeadModel, Part, save_model  # noqa: E402
from mimika.plugins.nurbs.primitives import SPHERE_KNOTS, lid_net, sphere_net  # noqa: E402
from tools.authoring.authoring import (  # noqa: E402
    Movements,
    control_parameters,
    paint_texture,
    smoothstep,
    sparse_target,
)
from tools.authoring.curves import CurveLayout, curve_angles, head_net  # noqa: E402
from tools.authoring.shaping import Feature, capsule, combine, ellipsoid, neck  # noqa: E402

# -- the description (metres; +y up, +z toward the viewer, x to the head's left) ----------

NET = (34, 22)  # control points: around the mouth (closed) x from the mouth to the neck
DEGREE = 3
CENTRE = np.array([0.0, -0.04, -0.02])  # rays to the surface start here (the head is star-shaped from it)
NECK_BASE = -0.19  # y of the ring where the curves end
MOUTH = np.array([0.0, -0.062, 0.097])  # front of the closed lips at the centre
EYE_CENTRES = (np.array([0.032, 0.012, 0.067]), np.array([-0.032, 0.012, 0.067]))
EYE_RADIUS = 0.0118


def neck_radius(y: np.ndarray) -> np.ndarray:
    """A neck that widens toward the shoulders below y = -0.15."""
    return 0.048 + 0.25 * np.maximum(0.0, -0.14 - y)


def pair(
    centre: tuple[float, float, float], radii: tuple[float, float, float], blend: float
) -> list[Feature]:
    """The same ellipsoid on both sides of the face (centre given for the head's left, +x)."""
    x, y, z = centre
    return [Feature(ellipsoid((side * x, y, z), radii), blend=blend) for side in (1.0, -1.0)]


SHAPE = [
    Feature(ellipsoid((0, 0.03, -0.004), (0.077, 0.098, 0.09))),  # cranium
    Feature(ellipsoid((0, 0.05, -0.016), (0.076, 0.078, 0.077)), blend=0.02),  # parietal
    Feature(ellipsoid((0, 0.012, -0.058), (0.06, 0.05, 0.04)), blend=0.02),  # occiput
    *pair((0.05, 0.0, 0.036), (0.019, 0.014, 0.028), blend=0.012),  # cheekbones
    Feature(ellipsoid((0, -0.046, 0.028), (0.05, 0.056, 0.07)), blend=0.02),  # jaw and mouth mass
    Feature(capsule((0.02, -0.094, 0.066), (0.054, -0.07, -0.01), 0.011), blend=0.022),  # mandible (left)
    Feature(capsule((-0.02, -0.094, 0.066), (-0.054, -0.07, -0.01), 0.011), blend=0.022),  # mandible (right)
    Feature(ellipsoid((0, -0.09, 0.068), (0.026, 0.02, 0.027)), blend=0.02),  # chin
    Feature(ellipsoid((0, -0.1, 0.04), (0.034, 0.011, 0.036)), blend=0.015),  # under the chin
    Feature(ellipsoid((0, 0.045, 0.03), (0.062, 0.052, 0.062)), blend=0.02),  # frontal bone
    *pair((0.051, -0.036, 0.006), (0.019, 0.034, 0.031), blend=0.022),  # masseters
    *pair((0.029, -0.051, 0.054), (0.021, 0.028, 0.03), blend=0.02),  # lower cheeks, beside the mouth
    *pair((0.032, -0.018, 0.058), (0.024, 0.024, 0.028), blend=0.02),  # cheeks, under the eyes
    *pair((0.045, -0.042, 0.028), (0.02, 0.034, 0.034), blend=0.025),  # between cheek and masseter
    Feature(neck((0.0, -0.02), neck_radius, top=-0.03), blend=0.018),
    Feature(capsule((0.036, 0.028, 0.08), (-0.036, 0.028, 0.08), 0.011), blend=0.012),  # brow ridge
    Feature(capsule((0, 0.012, 0.09), (0, -0.024, 0.109), 0.0075), blend=0.008),  # nose bridge
    Feature(ellipsoid((0, -0.027, 0.104), (0.013, 0.012, 0.014)), blend=0.01),  # nose tip
    Feature(ellipsoid((0, -0.046, 0.09), (0.022, 0.009, 0.011)), blend=0.01),  # upper lip, under the nose
    Feature(ellipsoid((0.014, -0.033, 0.095), (0.009, 0.008, 0.01)), blend=0.012),  # nostril wing
    Feature(ellipsoid((-0.014, -0.033, 0.095), (0.009, 0.008, 0.01)), blend=0.012),
    Feature(ellipsoid((0.082, 0.004, -0.014), (0.013, 0.032, 0.02)), blend=0.005),  # ear (left)
    Feature(ellipsoid((-0.082, 0.004, -0.014), (0.013, 0.032, 0.02)), blend=0.005),
    Feature(ellipsoid((0, 0.045, -0.012), (0.08, 0.088, 0.088)), blend=0.01),  # hair volume over the skull
    Feature(ellipsoid((0.032, 0.012, 0.087), (0.024, 0.0135, 0.02)), op="carve", blend=0.008),  # eye socket
    Feature(ellipsoid((-0.032, 0.012, 0.087), (0.024, 0.0135, 0.02)), op="carve", blend=0.008),
]

# Lip rings, from inside the mouth to the lip border: half width, half height above and
# below the lip line, depth relative to MOUTH (before the arch that wraps them round the teeth).
LIP_ROWS = [
    (0.019, 0.008, 0.009, -0.02),  # inner lining, toward the gums
    (0.021, 0.004, 0.0045, -0.01),  # inner lip
    (0.0235, 0.0004, 0.0004, -0.003),  # the lip line: upper and lower lips meet
    (0.0255, 0.0055, 0.0065, 0.003),  # vermilion, most forward
    (0.0295, 0.0105, 0.0125, None),  # lip border: on the face (depth found on SHAPE)
]
ARCH = 12.0  # the lips wrap round the teeth: depth -ARCH * x^2
U_DENSITY = (7.0, 1.1, 0.75)  # relative density of curves: over the top, at the sides, under the chin
FACE_SPACING = 0.03  # v spacing grows like log(1 + s / FACE_SPACING) from the lip border
LIP_SHARE = 0.2  # fraction of v on the lips
SMOOTH_U = 3e-2  # second-difference penalty of the fit round the mouth (ripple against detail)
SMOOTH_V = 1e-3  # the same along each curve
LOG_SHARE = 0.45  # the rest: this much log spacing (dense near the mouth), the remainder even


# -- construction (tools/authoring/curves.py) ------------------------------------------------


def layout() -> CurveLayout:
    """The description above, as the curve builder takes it."""
    return CurveLayout(
        net=NET,
        degree=DEGREE,
        centre=CENTRE,
        neck_base=NECK_BASE,
        neck_radius=neck_radius,
        mouth=MOUTH,
        lip_rows=tuple(LIP_ROWS),
        arch=ARCH,
        u_density=U_DENSITY,
        face_spacing=FACE_SPACING,
        lip_share=LIP_SHARE,
        log_share=LOG_SHARE,
        smooth_u=SMOOTH_U,
        smooth_v=SMOOTH_V,
    )


def build_head_net(dense_curves: int = 100) -> np.ndarray:
    return head_net(layout(), combine(SHAPE), dense_curves)


# -- eyes, lids, mouth cavity, colours ---------------------------------------------------

LID = {"azimuth": (-84, 84), "shape": (7, 4)}
UPPER_LID = {"far": 80.0, "open": 18.0, "closed": -17.0, "gap": 0.0011}
LOWER_LID = {"far": -80.0, "open": -28.0, "closed": -13.0, "gap": 0.0008}  # closed lids overlap
CAVITY = (np.array([0.0, -0.07, 0.062]), np.array([0.027, 0.024, 0.02]))  # centre, radii
TEETH = {"radius": 0.022, "depth": 0.012, "angle": 62.0, "edge": 0.0025, "top": 0.0095}  # upper front teeth
LOWER_TEETH = {
    "radius": 0.02,
    "depth": 0.0145,
    "angle": 58.0,
    "edge": -0.0035,
    "top": -0.0095,
}  # turn with the jaw
TOOTH = np.array([0.93, 0.91, 0.85])
JAW_HINGE = (0.0, -0.03, -0.02)

HEAD_TEXTURE = (2048, 768)  # texels across u (round the mouth) and along v
SKIN = np.array([0.86, 0.66, 0.56])
LIPS = np.array([0.72, 0.38, 0.38])
MOUTH_INSIDE = np.array([0.19, 0.06, 0.06])
HAIR = np.array([0.23, 0.16, 0.11])
# hairline round the head (degrees from the front, y): forehead, temple, a sideburn in front of
# the ear, over the ear, behind it, the nape
HAIRLINE = (
    [0, 25, 45, 58, 66, 72, 77, 81, 104, 112, 125, 180],
    [0.08, 0.077, 0.066, 0.056, 0.045, 0.0, -0.004, 0.036, 0.036, 0.0, -0.03, -0.05],
)
BROW = np.array([0.25, 0.17, 0.12])
SCLERA, IRIS, PUPIL = np.array([0.94, 0.93, 0.9]), np.array([0.30, 0.42, 0.55]), np.array([0.03, 0.03, 0.03])

# -- targets: recipes of named movements (amounts; "jaw" in degrees) ---------------------

VISEMES = {
    "sil": {},
    "PP": {"press": 1.0},
    "FF": {"lower_lip_tuck": 1.0, "jaw": 0.5},
    "TH": {"jaw": 4.0, "spread": 0.2},
    "DD": {"jaw": 4.5, "spread": 0.3},
    "kk": {"jaw": 5.5, "spread": 0.2},
    "CH": {"jaw": 3.0, "round": 0.6, "protrude": 0.8},
    "SS": {"jaw": 2.0, "spread": 0.6},
    "nn": {"jaw": 3.5, "spread": 0.2},
    "RR": {"jaw": 3.5, "round": 0.5, "protrude": 0.3},
    "aa": {"jaw": 13.0, "spread": 0.1},
    "E": {"jaw": 7.0, "spread": 0.7},
    "ih": {"jaw": 4.0, "spread": 0.9},
    "oh": {"jaw": 8.0, "round": 0.7, "protrude": 0.4},
    "ou": {"jaw": 3.5, "round": 1.0, "protrude": 1.0},
}
VISEME_REGIONS = ("lips", "jaw", "cheeks")
CLOSURES = {"PP": ("lips", "jaw"), "FF": ("lips",)}  # lip closure wins over the emotions here

EMOTIONS = {
    "neutral": ({}, {}),
    "joy": ({"smile": 1.7, "cheek_raise": 1.5, "jaw": 1.5, "spread": 0.3}, {"upper": -3.0, "lower": 9.0}),
    "sadness": ({"frown": 1.5, "brow_inner_up": 1.3}, {"upper": -9.0}),
    "anger": (
        {
            "brow_down": 3.0,
            "brow_inner_up": -3.0,
            "brow_together": 3.5,
            "press": 1.0,
            "frown": 0.6,
            "nose_wrinkle": 0.8,
        },
        {"upper": -7.0, "lower": 10.0},
    ),
    "fear": (
        {"brow_inner_up": 3.0, "brow_up": 1.4, "brow_together": 2.0, "stretch": 2.2, "jaw": 4.0},
        {"upper": 16.0, "lower": -4.0},
    ),
    "disgust": (
        {"sneer": 2.2, "upper_lip_raise": 1.0, "nose_wrinkle": 3.0, "brow_down": 1.8, "frown": 0.8},
        {"upper": -4.0, "lower": 10.0},
    ),
    "surprise": ({"brow_up": 1.0, "jaw": 5.5, "round": 0.3}, {"upper": 12.0}),
}
EMOTION_REGIONS = ("lips", "jaw", "cheeks", "brows", "nose")
TARGET_THRESHOLD = 1.5e-3  # metres: points a target moves less than this stay put (fewer points, same look)


def head_regions(net: np.ndarray, v_peak: np.ndarray) -> dict[str, np.ndarray]:
    """Control-point regions by where the neutral points sit."""
    n, m = net.shape[:2]
    x, y, z = net[..., 0], net[..., 1], net[..., 2]
    v = np.broadcast_to(v_peak[None, :], (n, m))
    lips = v <= LIP_SHARE + 0.045
    front = z > 0.0
    jaw = ~lips & (y < MOUTH[1] + 0.002) & (z > 0.0) & (y > -0.14)
    cheeks = ~lips & ~jaw & (np.abs(x) > 0.012) & (np.abs(x) < 0.075) & (y > -0.075) & (y < 0.004) & front
    nose = ~lips & ~cheeks & (np.abs(x) < 0.02) & (y > -0.052) & (y < 0.015) & (z > 0.08)
    brows = ~lips & (y > 0.004) & (y < 0.065) & (z > 0.035) & (np.abs(x) < 0.07)
    regions = {"lips": lips, "jaw": jaw, "cheeks": cheeks, "nose": nose, "brows": brows}
    return {name: np.flatnonzero(mask.ravel()) for name, mask in regions.items()}


def lip_gap(surface, nu: int = 97, nv: int = 193) -> float:
    """Opening at the mouth's centre: upper lip's lowest vertex above the lower lip's highest."""
    tess = surface.tessellate(nu, nv)
    v = np.linspace(0, 1, nv)
    rows = v <= LIP_SHARE
    upper = tess.points[0, rows]  # u = 0 runs up from the mouth centre
    lower = tess.points[nu // 2, rows]  # u = 1/2 runs down
    return float(upper[:, 1].min() - lower[:, 1].max())


def skin_colour(points: np.ndarray, normals: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    x, y, z = points[..., 0], points[..., 1], points[..., 2]
    rgb = np.broadcast_to(SKIN, points.shape).copy()
    # a little colour in the cheeks
    cheek = np.exp(-((np.hypot(np.abs(x) - 0.038, y + 0.022) / 0.018) ** 2)) * (z > 0.04)
    rgb += cheek[..., None] * np.array([0.04, -0.03, -0.03])
    # hair: above a hairline that falls from the forehead to the nape
    around = np.degrees(np.abs(np.arctan2(x, z + 0.01)))  # 0 at the front, 180 at the back
    hairline = np.interp(around, *HAIRLINE)
    hairline += 0.0015 * np.sin(np.radians(around) * 23.0)  # a slightly irregular line, not a cap's edge
    hair = smoothstep(hairline - 0.004, hairline + 0.008, y) * (z < 0.1)
    # strands: fine, slightly irregular light and dark bands running back from the hairline
    a = np.radians(around)
    strands = 0.6 * np.sin(a * 90.0 + y * 160.0) + 0.4 * np.sin(a * 151.0 - y * 110.0)
    hair_rgb = HAIR * (1.0 + 0.14 * strands[..., None])
    rgb = rgb * (1 - hair[..., None]) + hair_rgb * hair[..., None]
    # ears: a darker fold inside the rim, so that the ear reads from the side
    d_ear = np.hypot((y - 0.004) / 0.032, (z + 0.014) / 0.02)
    fold = np.exp(-(((d_ear - 0.55) / 0.16) ** 2)) * smoothstep(0.074, 0.084, np.abs(x)) * (1 - hair)
    rgb *= 1 - 0.22 * fold[..., None]
    # brows: arcs above the eyes
    for ex in (0.032, -0.032):
        t = (x - ex) / 0.022
        arc_y = EYE_CENTRES[0][1] + 0.019 + 0.004 * (1 - t**2) - 0.002 * t * np.sign(ex)
        brow = (np.abs(t) < 1.0) * smoothstep(0.0035, 0.002, np.abs(y - arc_y)) * (z > 0.055)
        brow *= smoothstep(1.0, 0.7, np.abs(t))
        rgb = rgb * (1 - brow[..., None]) + BROW * brow[..., None]
    # nostrils: faint ovals on the underside of the nose (dark ones blur into a moustache)
    for nx in (0.0075, -0.0075):
        d = np.hypot((x - nx) / 0.0035, (z - 0.1) / 0.005)
        nostril = (
            smoothstep(1.0, 0.4, d) * (np.abs(y + 0.04) < 0.006) * smoothstep(-0.7, -0.9, normals[..., 1])
        )
        rgb = rgb * (1 - 0.2 * nostril[..., None]) + np.array([0.45, 0.27, 0.23]) * 0.2 * nostril[..., None]
    # lips, and the dark inside of the mouth on the innermost rows
    lip = smoothstep(LIP_SHARE + 0.004, LIP_SHARE - 0.01, v)
    rgb = rgb * (1 - lip[..., None]) + LIPS * lip[..., None]
    inside = smoothstep(MOUTH[2] - 0.004, MOUTH[2] - 0.01, z + ARCH * x**2) * (v < LIP_SHARE)
    return rgb * (1 - inside[..., None]) + MOUTH_INSIDE * inside[..., None]


def eye_colour(centre: np.ndarray):
    def colour(points: np.ndarray, normals: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        d = points - centre
        angle = np.degrees(np.arccos(np.clip(d[..., 2] / np.linalg.norm(d, axis=-1), -1, 1)))
        iris = smoothstep(31.0, 29.0, angle)
        pupil = smoothstep(13.0, 11.5, angle)
        ring = np.exp(-(((angle - 29.5) / 2.0) ** 2)) * 0.5
        rgb = SCLERA * (1 - iris[..., None]) + (IRIS * (1 - 0.6 * ring[..., None])) * iris[..., None]
        return rgb * (1 - pupil[..., None]) + PUPIL * pupil[..., None]

    return colour


def lid_colour(side: str):
    def colour(points: np.ndarray, normals: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        margin = v if side == "upper" else 1 - v
        lash = smoothstep(0.12, 0.0, margin) * (0.9 if side == "upper" else 0.5)
        rgb = np.broadcast_to(SKIN * 0.97, points.shape)
        return rgb * (1 - lash[..., None]) + np.array([0.12, 0.08, 0.07]) * lash[..., None]

    return colour


def teeth_part(name: str, kind: str, t: dict) -> Part:
    """Front teeth: an arc of a cylinder behind the lips (upper: fixed to the skull; lower: kind "jaw")."""
    radius = t["radius"]
    angles = np.radians(np.linspace(-t["angle"], t["angle"], 7))
    heights = MOUTH[1] + np.sort(np.array([t["edge"], t["top"]]))
    axis_z = MOUTH[2] - t["depth"] - radius
    a, y = np.meshgrid(angles, heights, indexing="ij")
    pts = np.stack([radius * np.sin(a), y, axis_z + radius * np.cos(a)], -1)

    def colour(p: np.ndarray, n: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        gaps = 0.82 + 0.18 * np.abs(np.cos(u * 18 * np.pi)) ** 0.3  # faint lines between teeth
        return np.broadcast_to(TOOTH, p.shape) * gaps[..., None]

    part = Part(
        name,
        kind,
        pts,
        np.ones((7, 2)),
        clamped_uniform_knots(7, 3),
        clamped_uniform_knots(2, 1),
        3,
        1,
        color=tuple(TOOTH),
        specular=0.35,
        shininess=40.0,
        params={"hinge": list(JAW_HINGE)} if kind == "jaw" else {},
    )
    part.texture = paint_texture(part, 64, colour)
    return part


def build_model(dense_curves: int = 100) -> HeadModel:
    n, m = NET
    net = build_head_net(dense_curves)
    knots_u = np.linspace(0, 1, n + 1)
    knots_v = clamped_uniform_knots(m, DEGREE)
    head = Part(
        "head",
        "head",
        net,
        np.ones((n, m)),
        knots_u,
        knots_v,
        DEGREE,
        DEGREE,
        closed_u=True,
        color=tuple(SKIN),
        specular=0.15,
        shininess=20.0,
    )
    parts = [head]
    for side_name, centre in zip(("left", "right"), EYE_CENTRES, strict=False):
        pts, w = sphere_net(centre, EYE_RADIUS)
        eye = Part(
            f"eye_{side_name}",
            "eye",
            pts,
            w,
            *SPHERE_KNOTS,
            2,
            2,
            color=tuple(SCLERA),
            specular=0.6,
            shininess=80.0,
            params={"centre": centre.tolist(), "radius": EYE_RADIUS},
        )
        eye.texture = paint_texture(eye, 128, eye_colour(centre))
        parts.append(eye)
    for side_name, centre in zip(("left", "right"), EYE_CENTRES, strict=False):
        for side, angles in (("upper", UPPER_LID), ("lower", LOWER_LID)):
            params = {
                "eye": f"eye_{side_name}",
                "side": side,
                "centre": centre.tolist(),
                "radius": EYE_RADIUS + angles["gap"],
                "azimuth": list(LID["azimuth"]),
                "shape": list(LID["shape"]),
                **angles,
            }
            na, ne = LID["shape"]
            lid = Part(
                f"lid_{side}_{side_name}",
                "lid",
                lid_net(params, angles["open"]),
                np.ones((na, ne)),
                clamped_uniform_knots(na, 3),
                clamped_uniform_knots(ne, 3),
                3,
                3,
                color=tuple(SKIN),
                specular=0.15,
                shininess=20.0,
                params=params,
            )
            lid.texture = paint_texture(lid, 32, lid_colour(side))
            parts.append(lid)
    pts, w = sphere_net(CAVITY[0], 1.0)
    pts = CAVITY[0] + (pts - CAVITY[0]) * CAVITY[1]  # an affine map keeps the ellipsoid exact
    parts.append(
        Part(
            "mouth_cavity",
            "static",
            pts,
            w,
            *SPHERE_KNOTS,
            2,
            2,
            color=tuple(MOUTH_INSIDE * 0.6),
            specular=0.02,
            shininess=4.0,
        )
    )
    parts.append(teeth_part("teeth", "static", TEETH))
    parts.append(teeth_part("teeth_lower", "jaw", LOWER_TEETH))
    head.texture = paint_texture(head, HEAD_TEXTURE, skin_colour)
    info = {
        "mouth": MOUTH.tolist(),
        "lip_share": LIP_SHARE,
        "mouth_half_width": LIP_ROWS[2][0],
        "jaw_hinge": list(JAW_HINGE),
        "eye_x": float(EYE_CENTRES[0][0]),
        "eye_y": float(EYE_CENTRES[0][1]),
        "neck_base": NECK_BASE,
        "lip_gap": lip_gap(head.surface()),
    }
    u_peak, v_peak = control_parameters(n, m, DEGREE)
    angles = curve_angles(layout(), n)  # column i is fitted to the curves near angle psi_i
    psi = np.interp(u_peak, np.arange(n + 1) / n, np.r_[angles, angles[0] - 2 * np.pi])
    regions = head_regions(net, v_peak)
    moves = Movements(net, psi, v_peak, info)
    targets = {}
    for name, recipe in VISEMES.items():
        targets[name] = sparse_target(
            name,
            "viseme",
            moves.build(recipe),
            regions,
            VISEME_REGIONS,
            dominates=CLOSURES.get(name, ()),
            jaw=recipe.get("jaw", 0.0),
            threshold=TARGET_THRESHOLD,
        )
    for name, (recipe, lids) in EMOTIONS.items():
        targets[name] = sparse_target(
            name,
            "emotion",
            moves.build(recipe),
            regions,
            EMOTION_REGIONS,
            lids=lids,
            jaw=recipe.get("jaw", 0.0),
            threshold=TARGET_THRESHOLD,
        )
    return HeadModel("head", parts, targets, regions, info)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "plugins/nurbs/models/head.npz")
    args = parser.parse_args(argv)
    model = build_model()
    save_model(model, args.out)
    counts = {name: len(t.index) for name, t in model.targets.items()}
    print(f"head net {model.head.control.shape[:2]} = {model.head.control[..., 0].size} control points")
    print("control points moved per target: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    print(f"neutral lip gap {model.info['lip_gap'] * 1000:.2f} mm; wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
