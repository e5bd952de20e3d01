"""The picture guard (issue 25): a faster face must not be a worse one.

    .venv/bin/python tools/picture_guard.py                     # the default profile's face
    .venv/bin/python tools/picture_guard.py --set animator.detail=uniform

Renders the neutral face, every viseme and every emotion at 640x640, front and
three-quarter, with the profile's animator and with the reference (the same animator with
the paper's uniform tessellation at 120), in the video renderer's settings, and prints the
mean absolute difference over the head (the pixels that are not background in either
picture; hair and bust left off, being drawn the same in both), in 1/255 steps, per pose and at worst. The bar: at most 1.2 on every pose.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT)]

from mimika.pipeline.plugins import load_registry  # noqa: E402
from mimika.pipeline.profile import load_profile  # noqa: E402
from mimika.pipeline.stages import BuildContext  # noqa: E402
from mimika.plugins.gl.camera import ViewConfig  # noqa: E402
from mimika.plugins.gl.contact import SETTLE_S, pose_track, standard_poses  # noqa: E402
from mimika.plugins.gl.offscreen import Offscreen  # noqa: E402
from mimika.plugins.nurbs.animator import NurbsAnimator  # noqa: E402

BAR = 1.2
"""Mean absolute difference over the head, in 1/255, that the default picture may reach."""
REFERENCE = {"detail": "uniform", "tessellation": 120}
BARE = ("animator.hair=none", "animator.bust=false")
"""What the guard measures: the tessellated face, without the static parts around it."""
THREE_QUARTER = 35.0


@dataclass(frozen=True)
class Difference:
    label: str
    yaw: float
    mean: float
    """Mean absolute difference over the head's pixels, in 1/255 steps."""
    pixels: int


def profile_parts(profile: str, overrides: list[str]) -> tuple[NurbsAnimator.Config, ViewConfig]:
    stages = load_profile(profile, load_registry(), overrides, ["animator", "renderer"]).stages
    animator, renderer = stages["animator"].config, stages["renderer"].config
    assert isinstance(animator, NurbsAnimator.Config) and isinstance(renderer, ViewConfig)
    return animator, renderer


def render_poses(config: NurbsAnimator.Config, view: ViewConfig) -> list[np.ndarray]:
    """Each standard pose, front and three-quarter, as the video renderer draws it."""
    animator = NurbsAnimator(config, BuildContext(registry=load_registry()))
    offscreen = Offscreen(animator.topology(), view, moving=True)
    images = []
    try:
        for pose in standard_poses(THREE_QUARTER):
            for yaw in sorted({0.0, THREE_QUARTER} | {pose.yaw}):
                animator.bind(pose_track(pose.weights))
                offscreen.set_camera(view.camera.model_copy(update={"yaw": view.camera.yaw + yaw}))
                images.append(offscreen.image(animator.mesh_at(SETTLE_S)))
    finally:
        offscreen.release()
    return images


def labels() -> list[tuple[str, float]]:
    return [
        (pose.label, yaw)
        for pose in standard_poses(THREE_QUARTER)
        for yaw in sorted({0.0, THREE_QUARTER} | {pose.yaw})
    ]


def differences(profile: str = "default", overrides: tuple[str, ...] = ()) -> list[Difference]:
    """The profile's face against the reference, pose by pose: the face alone (no hair, no
    bust: drawn the same in both, they would only dilute the mean)."""
    config, view = profile_parts(profile, [*BARE, *overrides])
    reference = config.model_copy(update=REFERENCE)
    background = np.round(np.asarray(view.background) * 255).astype(np.int16)
    result = []
    tested, wanted = render_poses(config, view), render_poses(reference, view)
    for (label, yaw), a, b in zip(labels(), tested, wanted, strict=True):
        a, b = a.astype(np.int16), b.astype(np.int16)
        head = (np.abs(a - background).max(-1) > 2) | (np.abs(b - background).max(-1) > 2)
        result.append(Difference(label, yaw, float(np.abs(a - b)[head].mean()), int(head.sum())))
    return result


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--profile", default="default")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a profile override")
    args = parser.parse_args()
    started = time.perf_counter()
    found = differences(args.profile, tuple(args.set))
    for d in found:
        print(f"  {d.label:18s} yaw {d.yaw:4.0f}: {d.mean:.3f}/255 over {d.pixels} pixels")
    worst = max(found, key=lambda d: d.mean)
    print(
        f"picture guard ({args.profile} {' '.join(args.set)}): worst {worst.mean:.3f}/255 "
        f"({worst.label}, yaw {worst.yaw:.0f}), mean {np.mean([d.mean for d in found]):.3f}; "
        f"bar {BAR}; {time.perf_counter() - started:.0f} s"
    )


if __name__ == "__main__":
    main()
