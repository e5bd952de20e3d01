"""The contact sheet: the head in every viseme and every emotion, labelled, on one PNG,
to judge the model by eye (`mimika snapshot`)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from mimika.pipeline.api import ALL_CHANNELS, EXPRESSIONS, VISEMES, Animator, FaceTrack

from .camera import CameraConfig, ViewConfig
from .files import check_output_file
from .offscreen import Offscreen
from .snapshot import PNG, save_png

SETTLE_S = 1.0
"""Poses are sampled this long after their keys, past any easing the animator does."""


@dataclass(frozen=True)
class Pose:
    label: str
    weights: dict[str, float]
    yaw: float = 0.0


def standard_poses(three_quarter_yaw: float = 35.0) -> list[Pose]:
    """Neutral front and three-quarter, every viseme, every emotion at 100%."""
    poses = [Pose("neutral", {"sil": 1.0}), Pose("neutral 3/4", {"sil": 1.0}, three_quarter_yaw)]
    poses += [Pose(f"viseme {v}", {v: 1.0}) for v in VISEMES if v != "sil"]
    poses += [Pose(f"{e} 100%", {"sil": 1.0, e: 1.0}) for e in EXPRESSIONS]
    poses += [Pose("joy 3/4", {"sil": 1.0, "joy": 1.0}, three_quarter_yaw)]
    return poses


def pose_track(weights: dict[str, float]) -> FaceTrack:
    """Every channel held constant: the given weights, 0 elsewhere (eyes open, head still)."""
    track = FaceTrack(ALL_CHANNELS)
    for channel in ALL_CHANNELS:
        value = float(weights.get(channel, 0.0))
        track.add_keys(channel, [0.0, 2 * SETTLE_S], [value, value])
    track.finished = True
    return track


def _font(size: int) -> ImageFont.ImageFont | ImageFont.FreeTypeFont:
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow without FreeType sizes
        return ImageFont.load_default()


def contact_sheet(
    animator: Animator,
    poses: Sequence[Pose] | None = None,
    tile: int = 256,
    columns: int = 6,
    view: ViewConfig | None = None,
) -> Image.Image:
    """Render each pose with `animator` and lay the tiles out with their labels."""
    poses = list(poses if poses is not None else standard_poses())
    view = view or ViewConfig()
    view = view.model_copy(
        update={"size": (tile, tile), "samples": 4 if view.samples is None else view.samples}
    )
    label_h = max(16, tile // 10)
    rows = -(-len(poses) // columns)
    sheet = Image.new("RGB", (columns * tile, rows * (tile + label_h)), (250, 250, 248))
    draw = ImageDraw.Draw(sheet)
    font = _font(max(11, label_h * 2 // 3))
    offscreen = Offscreen(animator.topology(), view)
    try:
        for i, pose in enumerate(poses):
            animator.bind(pose_track(pose.weights))
            mesh = animator.mesh_at(SETTLE_S)
            camera: CameraConfig = view.camera.model_copy(update={"yaw": view.camera.yaw + pose.yaw})
            offscreen.set_camera(camera)
            image = offscreen.image(mesh)
            x, y = (i % columns) * tile, (i // columns) * (tile + label_h)
            sheet.paste(Image.fromarray(image), (x, y))
            draw.text(
                (x + tile / 2, y + tile + label_h / 2), pose.label, fill=(20, 20, 20), font=font, anchor="mm"
            )
    finally:
        offscreen.release()
    return sheet


def write_contact_sheet(animator: Animator, path: str | Path, **options) -> Path:
    path = check_output_file(Path(path), PNG, key="-o")
    save_png(np.asarray(contact_sheet(animator, **options)), path)
    return path
