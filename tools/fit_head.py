"""Fit the NURBS head to the ICT Face Model: skin surfaces, ARKit targets, parts; print the table.

    .venv/bin/python tools/fit_head.py [PATH_TO_NPZ] [--out plugins/nurbs/models/ict.npz]

PATH_TO_NPZ defaults to ../shared/ict-facekit/ict_face_model.npz (ICT-FaceKit, MIT
licence; see plugins/nurbs/models/ICT-LICENSE). The skin is fitted over the mesh's
own UV charts (tools/authoring/charts.py): one bicubic surface for the face chart
(M_Face), one for the back of the head and neck (M_BackHead), one for the mouth's
inside (the mouth socket island), each trimmed by a mask in texture space. Each of
the 53 blendshapes becomes a sparse displacement of the skin's control points.
"""

from __future__ import annotations

import argparse
import itertools
import json
import pickle
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mimika.plugins.nurbs.model import save_model  # noqa: E402
from tools.authoring.charts import (  # noqa: E402
    Chart,
    ChartFit,
    chart_mask,
    fit_chart,
    fit_dense_displacement,
    fit_displacement,
    make_chart,
    measure,
    trim_folds,
)
from tools.ict_model import build_model  # noqa: E402

DEFAULT_NPZ = ROOT.parent / "shared" / "ict-facekit" / "ict_face_model.npz"
UNIT = 0.01  # ICT is in centimetres; the model is in metres
EYE_TARGET = np.array([0.0, 0.012, 0.067])  # where the classic head's eyes are: the camera frames that
NARROW_FACE = 6705  # ICT's narrow face area is vertices 0..6705
MOUTH_SOCKET = (11248, 13293)
TARGET_TOLERANCE = 0.5e-3  # metres RMS over the vertices a target moves
NOSTRIL_UV = (0.40, 0.50, 0.60, 0.60)
"""(u0, v0, u1, v1) of the face chart where both nostrils' tubes converge to a point."""
NOSTRIL_OPENING_M = 0.5e-3
"""A ring round a nostril's apex is inside the nostril while its mean height is this far
above the lowest ring's (the opening): the tube rises about 9 mm into the nose."""
NOSTRIL_INSIDE_WEIGHT = 0.05
"""How much the fit follows the insides of the nostrils (1 elsewhere): a little, so the surface
dips into the opening without the flaps that following them fully made."""
NOSTRIL_RIM_RINGS = 4
"""Rings round each nostril's opening whose samples keep their chart parameters (no re-projection):
re-projected, they slid off a lobe of surface that then hung below the rim, unmeasured."""


@dataclass
class SkinPart:
    """One fitted chart: its name, samples, fit, trimming mask and measured error."""

    name: str
    chart: Chart
    shape: tuple[int, int]
    smooth: float = 1e-2
    """Second-difference penalty (charts.fit_chart): 1e-2 keeps the cheeks free of ripples; the
    face takes 8e-3 (at 6e-3 the upper lid's crease folded and its trim opened a hole)."""
    fit: ChartFit | None = None
    mask: np.ndarray | None = None
    error: np.ndarray | None = None
    folded: int = 0
    folds_left: int = 0
    """Test texels where the untrimmed fit folded over (cut away by the mask)."""


def _landmark_vertices(path: Path) -> list[int]:
    """ICT's own landmark vertex indices (its vertex_indices.json, beside the npz)."""
    try:
        indices = json.loads(path.read_text())["idx_to_landmark_verts"]
    except (OSError, ValueError, KeyError) as exc:
        raise SystemExit(f"fit_head: error: '{path}' has no ICT landmarks: {exc}") from None
    if len(indices) != 68:
        raise SystemExit(
            f"fit_head: error: '{path}': idx_to_landmark_verts has {len(indices)} points, not 68"
        )
    return [int(i) for i in indices]


class Ict:
    """The arrays of the ICT npz, positions moved into the model's frame (metres)."""

    def __init__(self, path: Path) -> None:
        try:
            data = np.load(path)
            self.neutral_cm = data["neutral"].astype(np.float64)
            self.uv = data["uv"].astype(np.float64)
            sizes = data["face_sizes"].astype(np.int64)
            self.face_material = data["face_material"]
            self.materials = [str(m) for m in data["materials"]]
            vertex_index, uv_index = data["face_vertex_indices"], data["face_uv_indices"]
            self.expression_names = [str(n) for n in data["expression_names"]]
            self.expressions = data["expression_deltas"].astype(np.float32) * UNIT
            self.identities = data["identity_deltas"].astype(np.float32) * UNIT
        except FileNotFoundError:
            raise SystemExit(f"fit_head: error: '{path}' does not exist (the ICT Face Model npz)") from None
        except (KeyError, OSError, ValueError) as exc:
            raise SystemExit(f"fit_head: error: '{path}' is not the ICT Face Model npz: {exc}") from None
        starts = np.r_[0, np.cumsum(sizes)]
        self.polygons_v = [vertex_index[a:b] for a, b in itertools.pairwise(starts)]
        self.polygons_uv = [uv_index[a:b] for a, b in itertools.pairwise(starts)]
        sclera = [self.material_vertices("M_ScleraLeft"), self.material_vertices("M_ScleraRight")]
        eyes_cm = np.array([self.neutral_cm[s].mean(0) for s in sclera])
        self.offset = EYE_TARGET - np.array([0.0, *(eyes_cm.mean(0)[1:] * UNIT)])
        self.neutral = self.neutral_cm * UNIT + self.offset
        self.landmarks = self.neutral[_landmark_vertices(path.with_name("vertex_indices.json"))]
        """ICT's 68 Multi-PIE landmarks on the neutral face (68, 3), model frame."""

    def material_polygons(self, name: str) -> np.ndarray:
        return np.flatnonzero(self.face_material == self.materials.index(name))

    def material_vertices(self, name: str) -> np.ndarray:
        return np.unique(np.concatenate([self.polygons_v[i] for i in self.material_polygons(name)]))

    def nostrils(self) -> tuple[np.ndarray, np.ndarray]:
        """ICT vertices inside the nostrils, and those round their openings (NOSTRIL_RIM_RINGS
        rings beyond). In the face chart each nostril is a tube whose rings shrink to an apex in
        a patch about one knot span wide (uv_face.png), which a bicubic over the chart cannot
        follow (it hung below the rim as flaps, up to 10 mm off). The rings round each apex
        (the vertex with the shortest uv edges in NOSTRIL_UV, one per side) are inside while
        they are higher than the opening (the first ring below which they stop going down)."""
        polys = [self.polygons_v[i] for i in self.material_polygons("M_Face")]
        polys_uv = [self.polygons_uv[i] for i in self.material_polygons("M_Face")]
        neighbours: dict[int, set[int]] = {}
        uv: dict[int, np.ndarray] = {}
        for pv, pt in zip(polys, polys_uv, strict=True):
            for k in range(len(pv)):
                a, b = int(pv[k]), int(pv[(k + 1) % len(pv)])
                neighbours.setdefault(a, set()).add(b)
                neighbours.setdefault(b, set()).add(a)
                uv[a] = self.uv[pt[k]]
        u0, v0, u1, v1 = NOSTRIL_UV
        box = [w for w, t in uv.items() if u0 < t[0] < u1 and v0 < t[1] < v1]
        spacing = {w: np.mean([np.linalg.norm(uv[w] - uv[x]) for x in neighbours[w]]) for w in box}
        inside: list[int] = []
        rim: list[int] = []
        for left in (True, False):
            apex = min((w for w in box if (uv[w][0] < 0.5) == left), key=spacing.__getitem__)
            rings, seen = [[apex]], {apex}
            while len(rings) < 40:
                ring = sorted({x for w in rings[-1] for x in neighbours[w]} - seen)
                seen.update(ring)
                rings.append(ring)
            heights = np.array([self.neutral[r, 1].mean() for r in rings])
            opening = int(np.argmax(np.diff(heights) >= 0.0))  # where the rings stop going down
            deep = heights[:opening] > heights[opening] + NOSTRIL_OPENING_M
            inside += [w for r, d in zip(rings, deep, strict=False) if d for w in r]
            rim += [w for r in rings[int(deep.sum()) : opening + NOSTRIL_RIM_RINGS] for w in r]
        return np.array(sorted(inside), np.int64), np.array(sorted(rim), np.int64)

    def chart(self, name: str, material: str, keep, box: tuple[float, float, float, float]) -> Chart:
        """The polygons of `material` whose vertices pass `keep`, over the uv `box`."""
        polys = [i for i in self.material_polygons(material) if keep(self.polygons_v[i])]
        return make_chart(
            name,
            self.neutral,
            self.uv,
            [self.polygons_v[i] for i in polys],
            [self.polygons_uv[i] for i in polys],
            box,
        )


def skin_parts(ict: Ict, scale: float = 1.0) -> list[SkinPart]:
    """The three skin charts and their control-net sizes (the mouth's 28 x 28: at 20 x 20 its
    socket could not follow mouthClose, 0.83 mm; at 28, 0.47 mm)."""
    lo, hi = MOUTH_SOCKET
    face = ict.chart("face", "M_Face", lambda v: True, (0.0, 0.0, 1.0, 1.0))
    inside, rim = ict.nostrils()
    face.weight = np.where(np.isin(face.vertex, inside), NOSTRIL_INSIDE_WEIGHT, 1.0)
    face.pinned = np.isin(face.vertex, np.r_[inside, rim])
    back = ict.chart("scalp", "M_BackHead", lambda v: v.max() < lo, (1.0, 0.0, 2.0, 1.0))
    mouth = ict.chart("mouth", "M_BackHead", lambda v: np.any((v >= lo) & (v <= hi)), (1.0, 0.66, 1.26, 1.0))
    s = lambda n: max(8, round(n * scale))  # noqa: E731
    return [
        SkinPart("face", face, (s(84), s(84)), smooth=8e-3),
        SkinPart("scalp", back, (s(36), s(36))),
        SkinPart("mouth", mouth, (s(28), s(28)), smooth=1e-4),
    ]


def fit_skin(parts: list[SkinPart], rounds: int = 5, mask_size: int = 1024) -> None:
    for part in parts:
        part.fit = fit_chart(part.chart, part.shape, smooth=part.smooth, rounds=rounds)
        size = mask_size if part.name == "face" else mask_size // 2
        part.mask, part.folded, part.folds_left = trim_folds(
            part.chart, part.fit, chart_mask(part.chart, size), size // 2
        )
        part.error = measure(part.chart, part.fit, part.mask)


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x**2))) * 1000.0


def fit_table(parts: list[SkinPart]) -> list[tuple[str, int, float, float, float, int]]:
    """Rows (region, vertices, RMS mm, p99 mm, max mm, folded texels left after trimming)."""
    rows = []
    for part in parts:
        assert part.error is not None and part.fit is not None
        err, vertex = part.error, part.chart.vertex
        fitted = np.ones(len(err), bool) if part.chart.weight is None else part.chart.weight == 1.0
        groups = [("all", fitted)]
        if part.name == "face":
            groups = [
                ("narrow face (0-6705)", fitted & (vertex <= NARROW_FACE)),
                ("rest of face chart", fitted & (vertex > NARROW_FACE)),
            ]
        if not fitted.all():
            groups.append(("nostril insides (not fitted)", ~fitted))
        fold = part.folds_left
        for label, sel in groups:
            e = err[sel]
            rows.append(
                (
                    f"{part.name}: {label}",
                    int(sel.sum()),
                    rms(e),
                    1000 * np.percentile(e, 99),
                    1000 * e.max(),
                    fold,
                )
            )
    return rows


def print_fit_table(parts: list[SkinPart]) -> None:
    total = sum(p.shape[0] * p.shape[1] for p in parts)
    print(
        f"skin control points: {' + '.join(f'{p.name} {p.shape[0]}x{p.shape[1]}' for p in parts)} = {total}"
    )
    print(f"{'region':34s} {'vertices':>8s} {'RMS mm':>7s} {'p99 mm':>7s} {'max mm':>7s} {'folds':>5s}")
    for label, count, r, p99, mx, fold in fit_table(parts):
        print(f"{label:34s} {count:8d} {r:7.3f} {p99:7.3f} {mx:7.2f} {fold:5d}")
    for p in parts:
        print(f"{p.name}: {p.folded} of {p.mask.size // 4} fold-test texels folded before trimming; cut away")


def target_smoothness(target: str, part: str) -> float:
    """The smoothness weight of a target's fit on a skin part: the skin's for the lids (more
    stops them short of shutting) and inside the mouth (mouthClose missed its 0.5 mm there);
    three times it on the rest of the face, where it keeps the cheeks from creasing
    (tools/crease.py), and more for the targets that pull the cheeks most (SMOOTHER)."""
    if part != "face" or target.startswith("eye"):
        return 1e-2
    return next((weight for prefix, weight in SMOOTHER.items() if target.startswith(prefix)), 3e-2)


SMOOTHER = {"noseSneer": 2e-1, "mouthUpperUp": 2e-1, "mouthPucker": 1e-1, "mouthFunnel": 1e-1}
"""Targets fitted smoother still: disgust's (noseSneer, mouthUpperUp) and ou's (mouthPucker,
mouthFunnel) left a crease at three times the skin's weight (tools/crease.py: disgust 14.6
-> 10.6, ou 12.7 -> 6.0 deg/mm); noseSneer's fit is then 0.499 mm RMS, at the bar."""


def fit_targets(ict: Ict, parts: list[SkinPart]) -> dict[str, list[tuple[np.ndarray, np.ndarray, float]]]:
    """Per ARKit name, per skin part: (flat indices, deltas, RMS) of the sparsest good target."""
    out = {}
    for e, name in enumerate(ict.expression_names):
        out[name] = []
        for part in parts:
            assert part.fit is not None
            delta = ict.expressions[e][part.chart.vertex].astype(np.float64)
            smooth = target_smoothness(name, part.name)
            out[name].append(
                fit_displacement(part.chart, part.fit, delta, TARGET_TOLERANCE, smooth=smooth, metric=True)
            )
    return out


def fit_identities(ict: Ict, parts: list[SkinPart], count: int) -> list[np.ndarray]:
    """Per skin part, (count, n*m, 3) float16 control displacements of ICT's first identities."""
    out = []
    for part in parts:
        assert part.fit is not None
        rows = [
            fit_dense_displacement(
                part.chart, part.fit, ict.identities[k][part.chart.vertex].astype(np.float64)
            )
            for k in range(count)
        ]
        out.append(np.stack(rows).astype(np.float16))
    return out


def print_target_table(names: list[str], targets: dict, parts: list[SkinPart]) -> None:
    print(f"{'target':18s} {'points':>6s} " + " ".join(f"{p.name + ' mm':>9s}" for p in parts))
    for name in names:
        count = sum(len(t[0]) for t in targets[name])
        print(f"{name:18s} {count:6d} " + " ".join(f"{1000 * t[2]:9.3f}" for t in targets[name]))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("npz", nargs="?", type=Path, default=DEFAULT_NPZ)
    parser.add_argument("--out", type=Path, default=ROOT / "plugins/nurbs/models/ict.npz")
    parser.add_argument("--scale", type=float, default=1.0, help="control points per side, times this")
    parser.add_argument("--no-targets", action="store_true", help="fit the skin only")
    parser.add_argument("--identities", type=int, default=20, help="ICT identity shapes to keep (of 100)")
    parser.add_argument("--skin-cache", type=Path, help="reuse (or write) the fitted skin here (a pickle)")
    parser.add_argument("--targets-cache", type=Path, help="reuse (or write) the fitted targets here")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    ict = Ict(args.npz)
    if args.skin_cache and args.skin_cache.exists():
        parts = pickle.loads(args.skin_cache.read_bytes())
    else:
        parts = skin_parts(ict, args.scale)
        fit_skin(parts)
        if args.skin_cache:
            args.skin_cache.write_bytes(pickle.dumps(parts))
    print_fit_table(parts)
    print(f"(skin fitted in {time.perf_counter() - start:.0f} s)")
    if args.no_targets:
        return 0
    if args.targets_cache and args.targets_cache.exists():
        targets = pickle.loads(args.targets_cache.read_bytes())
    else:
        targets = fit_targets(ict, parts)
        if args.targets_cache:
            args.targets_cache.write_bytes(pickle.dumps(targets))
    print_target_table(ict.expression_names, targets, parts)
    identities = fit_identities(ict, parts, args.identities)
    model = build_model(ict, parts, targets, identities)
    save_model(model, args.out)
    print(f"wrote {args.out} ({args.out.stat().st_size / 1e6:.1f} MB) in {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
