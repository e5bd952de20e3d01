"""The look issue's pictures in docs/ (issue 26), drawn as the video renderer draws the face.

    .venv/bin/python tools/looks_sheets.py            # writes the four sheets below into docs/

- docs/hair-styles.png: each hair style (and none), front, three-quarter and profile;
- docs/mouth-sheet.png: a 320x320 crop of the mouth in every viseme;
- docs/skin-tones.png: every tone of plugins/nurbs/looks.py's palette, with a hair colour that
  goes with it;
- docs/ict-identities.png: six identities drawn by seed (each with its drawn tone and hair).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT)]

from mimika.pipeline.channels import VISEMES  # noqa: E402
from mimika.pipeline.plugins import load_registry  # noqa: E402
from mimika.pipeline.stages import BuildContext  # noqa: E402
from mimika.plugins.gl.camera import CameraConfig, ViewConfig  # noqa: E402
from mimika.plugins.gl.contact import Pose, contact_sheet  # noqa: E402
from mimika.plugins.nurbs.animator import NurbsAnimator  # noqa: E402
from mimika.plugins.nurbs.looks import PLAUSIBLE_HAIR, SKIN_TONES  # noqa: E402
from tools.ict_compare import identities_sheet  # noqa: E402

PORTRAIT = ViewConfig(camera=CameraConfig(distance=0.62, target=(0.0, -0.03, 0.0)))
MOUTH = ViewConfig(camera=CameraConfig(distance=0.16, target=(0.0, -0.05, 0.06)))


def animator(**config: object) -> NurbsAnimator:
    return NurbsAnimator(NurbsAnimator.Config(model="ict", **config), BuildContext(registry=load_registry()))


def side_by_side(columns: list[Image.Image]) -> Image.Image:
    sheet = Image.new("RGB", (sum(c.width for c in columns), max(c.height for c in columns)), (250, 250, 248))
    x = 0
    for column in columns:
        sheet.paste(column, (x, 0))
        x += column.width
    return sheet


def hair_styles(path: Path, tile: int = 320) -> None:
    rows = []
    for style in ("short", "long", "none"):
        poses = [
            Pose(f"{style}, {view}", {"sil": 1.0}, yaw)
            for view, yaw in (("front", 0), ("3/4", 35), ("profile", 90))
        ]
        rows.append(contact_sheet(animator(hair=style), poses, tile=tile, columns=3, view=PORTRAIT))
    sheet = Image.new("RGB", (rows[0].width, sum(r.height for r in rows)), (250, 250, 248))
    for k, row in enumerate(rows):
        sheet.paste(row, (0, k * row.height))
    sheet.save(path)
    print(f"wrote {path}")


def mouth_sheet(path: Path, tile: int = 320) -> None:
    poses = [Pose(name, {name: 1.0}) for name in VISEMES]
    contact_sheet(animator(), poses, tile=tile, columns=8, view=MOUTH).save(path)
    print(f"wrote {path}")


def skin_tones(path: Path, tile: int = 256) -> None:
    columns = []
    for tone, hair in PLAUSIBLE_HAIR.items():
        colour = hair[min(1, len(hair) - 1)]
        pose = [Pose(f"{tone}, {colour}", {"sil": 1.0})]
        columns.append(
            contact_sheet(animator(skin=tone, hair_color=colour), pose, tile=tile, columns=1, view=PORTRAIT)
        )
    assert len(columns) == len(SKIN_TONES)
    side_by_side(columns).save(path)
    print(f"wrote {path}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs")
    args = parser.parse_args(argv)
    hair_styles(args.out / "hair-styles.png")
    mouth_sheet(args.out / "mouth-sheet.png")
    skin_tones(args.out / "skin-tones.png")
    identities_sheet(args.out / "ict-identities.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
