"""Side by side, same camera: ICT's own mesh and the fitted NURBS head (model: ict), neutral.

    .venv/bin/python tools/ict_compare.py [PATH_TO_NPZ] [-o docs/ict-compare.png]

The ICT mesh is drawn as its polygons (skin, eyes, teeth) with smooth vertex normals
and the fitted head's skin colour, so only the shape differs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mimika.pipeline.plugins import load_registry  # noqa: E402
from mimika.pipeline.scene import Mesh, PartTopology  # noqa: E402
from mimika.pipeline.stages import BuildContext  # noqa: E402
from mimika.plugins.gl.camera import CameraConfig, ViewConfig  # noqa: E402
from mimika.plugins.gl.contact import Pose, contact_sheet  # noqa: E402
from mimika.plugins.gl.offscreen import Offscreen  # noqa: E402
from mimika.plugins.nurbs.animator import NurbsAnimator  # noqa: E402
from tools.fit_head import DEFAULT_NPZ, Ict  # noqa: E402
from tools.ict_model import SCLERA, SKIN, TOOTH, vertex_normals  # noqa: E402

PARTS = (("skin", ("M_Face", "M_BackHead"), SKIN), ("eyes", ("M_ScleraLeft", "M_ScleraRight"), SCLERA))
PARTS += (("teeth", ("M_Teeth",), TOOTH),)


def ict_parts(ict: Ict) -> tuple[tuple[PartTopology, ...], tuple[np.ndarray, ...]]:
    """ICT materials as flat-coloured triangle parts and their (N, 6) vertices."""
    topologies, vertices = [], []
    for name, materials, colour in PARTS:
        polys = np.concatenate([ict.material_polygons(m) for m in materials])
        used = np.unique(np.concatenate([ict.polygons_v[i] for i in polys]))
        local = np.full(len(ict.neutral), -1)
        local[used] = np.arange(len(used))
        tris = [
            [local[p[0]], local[p[k]], local[p[k + 1]]]
            for p in (ict.polygons_v[i] for i in polys)
            for k in range(1, len(p) - 1)
        ]
        tris = np.array(tris, np.int64)
        pts = ict.neutral[used]
        normals = vertex_normals(pts, tris)
        topologies.append(
            PartTopology(
                name, tris.astype(np.uint32), np.zeros((len(pts), 2), np.float32), color=tuple(colour)
            )
        )
        vertices.append(np.hstack([pts, normals]).astype(np.float32))
    return tuple(topologies), tuple(vertices)


def render(
    parts: tuple[PartTopology, ...], mesh: Mesh, camera: CameraConfig, tile: int, cull: bool = True
) -> Image.Image:
    """One view; `cull=False` for ICT's mesh, whose polygons do not all wind one way (the
    fitted head is drawn as the renderers draw it, back faces culled)."""
    view = ViewConfig(camera=camera, size=(tile, tile), samples=4, cull_back_faces=cull)
    offscreen = Offscreen(parts, view)
    try:
        return Image.fromarray(offscreen.image(mesh))
    finally:
        offscreen.release()


def identities_sheet(path: Path, seeds: range = range(1, 7), tile: int = 320) -> None:
    """Six random identities (`animator.identity: {seed: N}`), neutral and joy, one column each."""
    poses = [Pose("neutral", {"sil": 1.0}), Pose("joy, 3/4", {"sil": 1.0, "joy": 1.0}, 30.0)]
    view = ViewConfig(camera=CameraConfig(distance=0.5, target=(0.0, -0.01, 0.0)))
    columns = []
    for seed in seeds:
        config = NurbsAnimator.Config(model="ict", identity={"seed": seed})
        animator = NurbsAnimator(config, BuildContext(registry=load_registry()))
        labelled = [Pose(f"seed {seed}, {p.label}", p.weights, p.yaw) for p in poses]
        columns.append(contact_sheet(animator, labelled, tile=tile, columns=1, view=view))
    sheet = Image.new("RGB", (sum(c.width for c in columns), columns[0].height), (250, 250, 248))
    for k, column in enumerate(columns):
        sheet.paste(column, (k * column.width, 0))
    sheet.save(path)
    print(f"wrote {path}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("npz", nargs="?", type=Path, default=DEFAULT_NPZ)
    parser.add_argument("-o", "--output", type=Path, default=ROOT / "docs" / "ict-compare.png")
    parser.add_argument("--tile", type=int, default=448)
    parser.add_argument("--identities", type=Path, help="also write six random identities here")
    args = parser.parse_args(argv)
    if args.identities:
        identities_sheet(args.identities)
    ict = Ict(args.npz)
    topo, verts = ict_parts(ict)
    animator = NurbsAnimator(NurbsAnimator.Config(model="ict"), BuildContext(registry=load_registry()))
    fitted = animator.mesh_at(0.0)
    views = [("front", 0.0), ("three-quarter", 35.0), ("profile", 90.0)]
    tile, label = args.tile, 28
    sheet = Image.new("RGB", (tile * len(views), 2 * (tile + label)), (250, 250, 248))
    draw = ImageDraw.Draw(sheet)
    for col, (name, yaw) in enumerate(views):
        camera = CameraConfig(distance=0.5, yaw=yaw, target=(0.0, -0.01, 0.0))
        for row, (what, image) in enumerate(
            (
                ("ICT mesh", render(topo, Mesh(verts), camera, tile, cull=False)),
                ("fitted NURBS", render(animator.topology(), fitted, camera, tile)),
            )
        ):
            x, y = col * tile, row * (tile + label)
            sheet.paste(image, (x, y))
            draw.text((x + tile / 2, y + tile + label / 2), f"{what}, {name}", fill=(20, 20, 20), anchor="mm")
    sheet.save(args.output)
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
