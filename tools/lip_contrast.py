"""How far the lips stand out from the skin in the picture (issue 26: CIEDE2000 >= 8).

    .venv/bin/python tools/lip_contrast.py                  # the default profile's face
    .venv/bin/python tools/lip_contrast.py --set animator.identity=7

Renders the neutral face from the front at 640x640 in the video renderer's settings, takes
the median colour of a small patch round each point the model file names in info "samples"
(the middle of each lip's vermilion and of each cheek, placed by tools/ict_model.py from ICT's
landmarks), and prints the CIEDE2000 difference of each lip against each cheek, lit as drawn.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from coloraide import Color

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT)]

from mimika.pipeline.plugins import load_registry  # noqa: E402
from mimika.pipeline.stages import BuildContext  # noqa: E402
from mimika.plugins.gl.camera import projection_matrix, view_matrix  # noqa: E402
from mimika.plugins.gl.contact import SETTLE_S, pose_track  # noqa: E402
from mimika.plugins.gl.offscreen import Offscreen  # noqa: E402
from mimika.plugins.nurbs.animator import NurbsAnimator  # noqa: E402
from tools.picture_guard import profile_parts  # noqa: E402

BAR = 8.0
"""The least CIEDE2000 difference between a lip and a cheek."""
PATCH = 2
"""Half-side in pixels of the patch whose median colour is a sample's."""


def delta_e(a: np.ndarray, b: np.ndarray) -> float:
    """CIEDE2000 between two sRGB colours in 0..255."""
    return float(Color("srgb", list(a / 255.0)).delta_e(Color("srgb", list(b / 255.0)), method="2000"))


def sample_colours(profile: str = "default", overrides: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """Each named sample point's median colour (0..255) in the neutral front picture."""
    config, view = profile_parts(profile, list(overrides))
    animator = NurbsAnimator(config, BuildContext(registry=load_registry()))
    samples = animator.model.info.get("samples")
    if not samples:
        raise SystemExit(
            f"lip_contrast: error: model '{config.model}' names no sample points (info 'samples')"
        )
    offscreen = Offscreen(animator.topology(), view, moving=True)
    try:
        animator.bind(pose_track({}))
        mesh = animator.mesh_at(SETTLE_S)
        image = offscreen.image(mesh)
    finally:
        offscreen.release()
    w, h = view.size
    clip = projection_matrix(view.camera, w / h) @ view_matrix(view.camera) @ np.asarray(mesh.model)
    colours = {}
    for name, point in samples.items():
        x, y, _, q = clip @ np.array([*point, 1.0])
        col, row = round((x / q + 1) / 2 * w), round((1 - y / q) / 2 * h)
        patch = image[row - PATCH : row + PATCH + 1, col - PATCH : col + PATCH + 1].reshape(-1, 3)
        colours[name] = np.median(patch, axis=0)
    return colours


def contrasts(colours: dict[str, np.ndarray]) -> dict[tuple[str, str], float]:
    lips = [n for n in colours if n.endswith("lip")]
    cheeks = [n for n in colours if n.endswith("cheek")]
    return {(lip, cheek): delta_e(colours[lip], colours[cheek]) for lip in lips for cheek in cheeks}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", default="default")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE")
    args = parser.parse_args(argv)
    colours = sample_colours(args.profile, tuple(args.overrides))
    for name, rgb in colours.items():
        print(f"{name:12s} rgb {rgb[0]:5.1f} {rgb[1]:5.1f} {rgb[2]:5.1f}")
    found = contrasts(colours)
    for (lip, cheek), value in found.items():
        print(f"{lip} against {cheek}: CIEDE2000 {value:.1f}")
    worst = min(found.values())
    print(f"least {worst:.1f} (bar {BAR:.0f}): {'met' if worst >= BAR else 'NOT met'}")
    return 0 if worst >= BAR else 1


if __name__ == "__main__":
    raise SystemExit(main())
