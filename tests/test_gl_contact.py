"""Contact sheet: every pose rendered, labelled and different where it should be."""

from __future__ import annotations

import numpy as np
from ci import missing
from click.testing import CliRunner
from PIL import Image

from mimika.pipeline.errors import PluginError
from mimika.pipeline.plugins import load_registry
from mimika.pipeline.scene import Mesh, PartTopology
from mimika.pipeline.stages import Animator
from mimika.pipeline.track import FaceTrack
from mimika.plugins.gl.contact import contact_sheet, pose_track, standard_poses, write_contact_sheet
from mimika.plugins.gl.shapes import head_with_mouth_mesh, head_with_mouth_topology

TILE = 96


class SphereAnimator(Animator):
    """A real (if simple) animator: the mouth opens with the open visemes, the head tilts with joy."""

    def bind(self, track: FaceTrack) -> None:
        self.track = track

    def topology(self) -> tuple[PartTopology, ...]:
        return head_with_mouth_topology(24)

    def mesh_at(self, time: float) -> Mesh:
        w = self.track.sample_dict(time)
        mesh = head_with_mouth_mesh(24, w["aa"] + w["oh"] * 0.7 + w["E"] * 0.5, time)
        angle = 0.3 * w["joy"]
        mesh.model = np.eye(4, dtype=np.float32)
        mesh.model[:2, :2] = [[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]]
        return mesh


def animator() -> Animator:
    try:
        return load_registry().get("animator", "nurbs").factory()
    except PluginError:
        return SphereAnimator()


def tiles(sheet: Image.Image, count: int, columns: int = 6) -> list[np.ndarray]:
    array = np.asarray(sheet)
    label = array.shape[0] // (-(-count // columns)) - TILE
    return [
        array[(i // columns) * (TILE + label) : (i // columns) * (TILE + label) + TILE + label,
              (i % columns) * TILE : (i % columns + 1) * TILE]
        for i in range(count)
    ]  # fmt: skip


def test_pose_track_holds_every_channel():
    track = pose_track({"aa": 1.0, "joy": 0.5})
    values = track.sample_dict(1.0)
    assert values["aa"] == 1.0 and values["joy"] == 0.5
    assert values["sil"] == 0.0 and values["blink"] == 0.0


def test_contact_sheet_has_every_pose_labelled():
    poses = standard_poses()
    labels = [p.label for p in poses]
    assert "neutral" in labels and "neutral 3/4" in labels
    assert {"viseme aa", "viseme PP", "viseme ou", "joy 100%", "surprise 100%", "disgust 100%"} <= set(labels)
    sheet = contact_sheet(animator(), poses, tile=TILE)
    assert sheet.size == (6 * TILE, 4 * (TILE + sheet.size[1] // 4 - TILE))
    parts = tiles(sheet, len(poses))
    by_label = dict(zip(labels, parts, strict=True))
    for label, part in by_label.items():
        picture, strip = part[:TILE], part[TILE:]
        assert picture.std() > 8, f"{label}: empty tile"
        assert (strip.sum(axis=2) < 200).sum() > 10, f"{label}: no label text"
    neutral = by_label["neutral"][:TILE].astype(int)
    assert np.abs(by_label["viseme aa"][:TILE] - neutral).sum(axis=2).max() > 60  # the mouth opened
    assert np.abs(by_label["neutral 3/4"][:TILE] - neutral).sum(axis=2).max() > 60  # another view


def test_write_contact_sheet(tmp_path):
    path = write_contact_sheet(animator(), tmp_path / "sheet.png", tile=TILE, columns=8)
    image = Image.open(path)
    assert image.size[0] == 8 * TILE and np.asarray(image).std() > 10


def test_snapshot_command(tmp_path):
    import click

    from mimika.plugins.gl import mimika_commands

    try:
        load_registry().get("animator", "nurbs")
    except PluginError:
        missing("the nurbs animator is not installed")
    group = click.Group()
    mimika_commands(cli=group)
    out = tmp_path / "cs.png"
    result = CliRunner().invoke(group, ["snapshot", "-o", str(out), "--tile", "64"])
    assert result.exit_code == 0, result.output
    assert Image.open(out).size[0] == 6 * 64
