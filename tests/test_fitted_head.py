"""The head fitted to the ICT Face Model (model: ict): the committed file, its rig, and refits.

Tests that refit need ../shared/ict-facekit/ict_face_model.npz; they skip without it,
except under CI, where the data is present and they must run.
"""

from __future__ import annotations

import sys
from pathlib import Path

import budgets
import numpy as np
import pytest
from ci import missing

from mimika.pipeline.channels import ALL_CHANNELS, EXPRESSIONS, VISEMES
from mimika.pipeline.errors import ConfigError
from mimika.pipeline.plugins import load_registry
from mimika.pipeline.stages import BuildContext
from mimika.pipeline.track import FaceTrack
from mimika.plugins.nurbs.animator import NurbsAnimator
from mimika.plugins.nurbs.model import HeadModel, ict_model_path, load_model
from mimika.plugins.nurbs.rig import RECIPES, ArkitRig, load_recipes

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from tools.flood import flood  # noqa: E402
from tools.ict_model import kept_texels, standing_out  # noqa: E402
from tools.mouth_trim import CLOSING_HALF, close_rows  # noqa: E402

pytestmark = budgets.RENDER

NPZ = ROOT.parent / "shared" / "ict-facekit" / "ict_face_model.npz"


def needs_ict() -> None:
    if not NPZ.exists():
        missing(f"the ICT Face Model npz is not here ({NPZ})")


@pytest.fixture(scope="module")
def model() -> HeadModel:
    return load_model(ict_model_path())


@pytest.fixture(scope="module")
def animator() -> NurbsAnimator:
    return NurbsAnimator(
        NurbsAnimator.Config(model="ict", tessellation=48, detail="uniform"),
        BuildContext(registry=load_registry()),
    )  # the paper's grid (tests/test_nurbs_detail.py has the adaptive one)


def track_with(values: dict[str, float], at: float = 1.0) -> FaceTrack:
    track = FaceTrack((*ALL_CHANNELS, *sorted(v for v in values if v not in ALL_CHANNELS)))
    for name, value in values.items():
        track.add_key(name, 0.0, 0.0)
        track.add_key(name, at, value)
    return track


def posed(animator: NurbsAnimator, values: dict[str, float]) -> dict[str, np.ndarray]:
    animator.bind(track_with(values))
    mesh = animator.mesh_at(1.0)
    return {p.name: v for p, v in zip(animator.topology(), mesh.vertices, strict=True)}


def test_the_model_file_is_small_and_carries_the_licence(model: HeadModel) -> None:
    path = ict_model_path()
    assert path.stat().st_size < 6e6
    licence = (path.parent / "ICT-LICENSE").read_text()
    assert "MIT" in licence and "Permission is hereby granted" in licence
    assert {"face", "scalp", "mouth", "eye_left", "eye_right", "teeth", "gums", "lashes"} <= {
        p.name for p in model.parts
    }
    assert len([t for t in model.targets.values() if t.kind == "arkit"]) == 53 + 2  # ICT's and the tongue's


def test_skin_textures_trim_the_eyes_and_mouth(model: HeadModel) -> None:
    alpha = model.head.texture[..., 3]
    h, w = alpha.shape
    assert alpha[h // 2, w // 2] == 255  # the nose
    # the mouth hole sits on the centre line a little above the chart's middle (v = 0.43)
    column = alpha[:, w // 2]
    assert np.any(column[int(h * 0.5) : int(h * 0.62)] == 0)
    assert 0.02 < np.mean(alpha == 0) < 0.2


def test_the_mouth_opening_is_trimmed_without_notches(model: HeadModel) -> None:
    """Closing the mouth opening along its rows trims nothing more (tools/mouth_trim.py): the
    fold-by-fold trim had left a notch of kept surface reaching into it, which folded up as a
    fin in front of the lower incisors in oh (92 texels of the shipped texture)."""
    alpha = model.head.texture[..., 3]
    h, w = alpha.shape
    trimmed = alpha < 128
    below = trimmed[int(h * 0.5) : int(h * 0.62), w // 2]
    seed = np.zeros_like(trimmed)
    seed[int(h * 0.5) + int(np.argmax(below)), w // 2] = True
    opening = flood(trimmed, seed)
    assert 1000 < opening.sum() < 0.01 * alpha.size
    assert not np.any(close_rows(opening, round(CLOSING_HALF * w)) & ~trimmed)


def test_the_scalp_is_trimmed_where_it_stands_out_through_the_face(model: HeadModel) -> None:
    """Where the scalp stands out in front of the face's kept surface, it is trimmed
    (tools/cover_trim.py): fitted apart, the two crossed along the face's border, and a wedge
    of scalp stood out through the cheek below each ear (91 texels of the old texture)."""
    scalp, face = model.part("scalp"), model.head
    size = scalp.texture.shape[0]
    kept = kept_texels(scalp, size)
    left = standing_out(kept, scalp.surface().tessellate(size, size).points, face)
    assert left.sum() <= 9  # the smoothed alpha's 1/2 level is the mask to a texel
    assert kept.sum() > 0.5 * kept.size  # the back of the head is still there


def test_every_recipe_names_real_channels_and_all_visemes_and_emotions_have_one(model: HeadModel) -> None:
    names = [t.name for t in model.targets.values()]
    recipes, closures = load_recipes(RECIPES, names)
    assert set(VISEMES) <= set(recipes) and set(EXPRESSIONS) <= set(recipes)
    assert set(closures) == {"PP", "FF"}
    assert recipes["PP"]["mouthClose"] == recipes["PP"]["jawOpen"]  # mouthClose sits on top of jawOpen


def test_a_bad_recipe_is_one_clear_error(model: HeadModel, tmp_path: Path) -> None:
    bad = tmp_path / "r.yaml"
    bad.write_text("visemes:\n  aa: {jawOpn: 0.5}\n")
    with pytest.raises(ConfigError, match=r"r.yaml: visemes.aa.jawOpn: not an ARKit channel"):
        ArkitRig(model, bad)
    bad.write_text("visemes:\n  aa: [jawOpen]\n")
    with pytest.raises(ConfigError, match=r"visemes.aa: expected a mapping"):
        ArkitRig(model, bad)
    bad.write_text("emotions:\n  glee: {mouthSmile: 1}\n")
    with pytest.raises(ConfigError, match=r"emotions.glee: unknown emotion"):
        ArkitRig(model, bad)


def test_open_vowels_open_the_jaw_and_move_the_lower_teeth(animator: NurbsAnimator) -> None:
    rest = posed(animator, {})
    open_ = posed(animator, {"aa": 1.0})
    drop = rest["teeth"][:, 1] - open_["teeth"][:, 1]
    assert drop.max() > 0.005  # the lower teeth go down with jawOpen
    assert np.percentile(drop, 10) < 1e-4  # the upper teeth stay
    assert np.max(rest["face"][:, 1] - open_["face"][:, 1]) > 0.006  # the chin goes down


def test_blink_closes_the_lids_and_arkit_channels_drive_the_face(animator: NurbsAnimator) -> None:
    rest = posed(animator, {})
    blink = posed(animator, {"blink": 1.0})
    moved = np.linalg.norm(blink["face"][:, :3] - rest["face"][:, :3], axis=1)
    assert moved.max() > 0.004
    assert np.all(blink["teeth"] == rest["teeth"])
    smile = posed(animator, {"mouthSmile_L": 1.0})
    side = smile["face"][:, 0] - rest["face"][:, 0]
    assert side.max() > 0.004 and side.min() > -0.004  # the left corner (+x) pulls out


def test_lips_close_for_pp_under_a_smile(animator: NurbsAnimator) -> None:
    rig = animator.rig
    assert rig is not None
    smile = rig.arkit_weights({"joy": 1.0})
    both = rig.arkit_weights({"joy": 1.0, "PP": 1.0})
    k = rig.index["mouthSmile_L"]
    assert both[k] < 0.05 < smile[k]  # the smile yields to the closure
    assert both[rig.index["cheekSquint_L"]] == smile[rig.index["cheekSquint_L"]]


def test_refit_of_the_mouth_chart_meets_its_bar() -> None:
    needs_ict()
    sys.path.insert(0, str(ROOT))
    from tools import fit_head

    ict = fit_head.Ict(NPZ)
    mouth = [p for p in fit_head.skin_parts(ict) if p.name == "mouth"]
    fit_head.fit_skin(mouth)
    (row,) = fit_head.fit_table(mouth)
    assert row[2] < 0.5 and row[3] < 1.5 and row[5] == 0  # RMS, p99 (mm), folds left
    jaw = ict.expression_names.index("jawOpen")
    delta = ict.expressions[jaw][mouth[0].chart.vertex].astype(np.float64)
    from tools.authoring.charts import fit_displacement

    index, _, err = fit_displacement(mouth[0].chart, mouth[0].fit, delta, 0.5e-3)
    assert err <= 0.5e-3 and 0 < len(index) < 600
    # mouthClose, the hardest target inside the mouth (0.83 mm on the old 20 x 20 socket net)
    close = ict.expression_names.index("mouthClose")
    delta = ict.expressions[close][mouth[0].chart.vertex].astype(np.float64)
    index, _, err = fit_displacement(mouth[0].chart, mouth[0].fit, delta, 0.5e-3)
    assert err <= 0.5e-3 and 0 < len(index) < 600


def test_the_nostrils_insides_are_found_and_left_to_the_smoothness() -> None:
    """Each nostril's tube (rings round its apex in the face chart) is found on both sides alike,
    lies above its opening, and the face fit does not follow it (weight below 1), while the
    rings round the opening keep their chart parameters."""
    needs_ict()
    sys.path.insert(0, str(ROOT))
    from tools import fit_head

    ict = fit_head.Ict(NPZ)
    inside, rim = ict.nostrils()
    left, right = inside[ict.neutral[inside, 0] < 0], inside[ict.neutral[inside, 0] > 0]
    assert 100 < len(left) == len(right) < 400
    assert len(np.intersect1d(inside, rim)) == 0 and len(rim) > 50
    assert ict.neutral[inside, 1].mean() > ict.neutral[rim, 1].mean() + 0.003  # the tube rises into the nose
    face = fit_head.skin_parts(ict)[0]
    chart = face.chart
    assert chart.weight is not None and chart.pinned is not None
    assert np.all(chart.weight[np.isin(chart.vertex, inside)] < 1.0)
    assert np.all(chart.weight[~np.isin(chart.vertex, inside)] == 1.0)
    assert np.all(chart.pinned[np.isin(chart.vertex, rim)])


def test_identities_change_the_face_and_keep_the_targets_working() -> None:
    registry = load_registry()

    def face(identity: object, weights: dict[str, float]) -> np.ndarray:
        config = NurbsAnimator.Config(model="ict", tessellation=24, identity=identity, detail="uniform")
        return posed(NurbsAnimator(config, BuildContext(registry=registry)), weights)["face"][:, :3]

    base, seeded, again = face(None, {}), face({"seed": 3}, {}), face({"seed": 3}, {})
    assert np.array_equal(seeded, again)
    change = np.linalg.norm(seeded - base, axis=1)
    assert change.max() > 0.003  # a different face
    opened = face({"seed": 3}, {"aa": 1.0})
    assert np.max(seeded[:, 1] - opened[:, 1]) > 0.006  # the same targets open its jaw
    assert np.allclose(face([0.0, 0.0], {}), base, atol=1e-6)


def test_bad_identities_are_clear_errors() -> None:
    registry = load_registry()
    with pytest.raises(ConfigError, match="model 'classic' has no identity shapes"):
        NurbsAnimator(
            NurbsAnimator.Config(model="classic", identity={"seed": 1}), BuildContext(registry=registry)
        )
    with pytest.raises(ConfigError, match="1000 coefficients"):
        NurbsAnimator(
            NurbsAnimator.Config(model="ict", identity=[0.1] * 1000), BuildContext(registry=registry)
        )


def test_triangles_wholly_trimmed_away_are_not_drawn(animator: NurbsAnimator) -> None:
    from mimika.plugins.nurbs.surface import grid_indices

    face = next(p for p in animator.topology() if p.name == "face")
    n = int(np.sqrt(face.vertex_count))
    full = grid_indices(n, n)
    assert 0 < len(full) - len(face.indices) < len(full) // 2
    kept = {tuple(t) for t in face.indices.tolist()}
    dropped = np.array([t for t in full.tolist() if tuple(t) not in kept])
    alpha = face.texture[..., 3]
    h, w = alpha.shape
    uv = face.uv[dropped.ravel()]
    cols = np.clip((uv[:, 0] * w).astype(int), 0, w - 1)
    rows = np.clip(((1 - uv[:, 1]) * h).astype(int), 0, h - 1)
    assert np.all(alpha[rows, cols] < 128)  # every corner of a dropped triangle is cut away


def test_the_face_and_the_back_of_the_head_meet_with_one_normal(animator: NurbsAnimator) -> None:
    """The face's vertices along its seam with the scalp are drawn onto the scalp surface and
    turned to its normal (a half or more of the way on the edge's side of the band), so the
    two shade as one surface there; unwelded, each stands off the other as it was fitted."""
    from mimika.plugins.nurbs.fitting import Grid, evaluate, project

    (weld,) = [w for slot, _, w in animator._welds if animator.model.parts[slot].name == "face"]
    edge = weld.weight[:, 0] >= 0.5
    assert edge.sum() > 50  # the seam runs from the crown down the neck
    scalp = animator.model.part("scalp")
    grid = Grid(scalp.knots_u, scalp.knots_v)

    def off_scalp(vertices: np.ndarray, net: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distance to the scalp surface (posed as `net`) and the cosine between the normals there."""
        p = vertices[weld.vertex[edge]].astype(np.float64)
        gu, gv = np.meshgrid(np.linspace(0, 1, 80), np.linspace(0, 1, 80), indexing="ij")
        samples = evaluate(grid, net, gu.ravel(), gv.ravel())[0]
        start = np.argmin(np.linalg.norm(p[:, None, :3] - samples[None], axis=2), axis=1)
        u, v, dist = project(grid, net, p[:, :3], gu.ravel()[start], gv.ravel()[start], steps=10)
        _, su, sv = evaluate(grid, net, u, v)
        n = np.cross(su, sv)
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        return dist, np.abs(np.einsum("kc,kc->k", n, p[:, 3:]))

    gap_raw, cos_raw = off_scalp(animator._tess["face"].evaluate(), scalp.control)
    gap, cos = off_scalp(posed(animator, {})["face"], scalp.control)
    assert np.median(gap) <= 0.55 * np.median(gap_raw)
    assert np.percentile(cos, 10) > np.percentile(cos_raw, 10) and np.percentile(cos, 10) > 0.94
    # posed: mouthStretch moves the neck's two surfaces differently (welded by the neutral
    # offsets, 5% of the seam stood over 1.1 mm off the scalp); the weld follows the posed scalp
    rig = animator.rig
    assert rig is not None
    weights = {"mouthStretch_L": 1.0, "mouthStretch_R": 1.0}
    scalp_net = rig.net(rig.skin_pose(rig.arkit_weights(weights)), 1).copy()
    gap_posed, cos_posed = off_scalp(posed(animator, weights)["face"], scalp_net)
    assert np.percentile(gap_posed, 95) <= 1.5 * np.percentile(gap, 95)
    assert np.percentile(cos_posed, 10) > 0.94


def test_eyes_turn_with_gaze_and_with_arkit_eye_look_curves(animator: NurbsAnimator) -> None:
    """The eyeballs (spheres: their texture's iris shows where they look) turn with gaze_x and
    with eyeLookOut_L / eyeLookIn_R from a track, the same way, each eye by its own channels."""
    centre = {p.name: np.asarray(p.params["centre"]) for p in animator.model.parts if p.kind == "eye"}

    def iris(vertices: dict[str, np.ndarray], eye: str) -> np.ndarray:
        """Where the eye's front pole (its vertex farthest along +z at rest) now points."""
        front = int(np.argmax(rest[eye][:, 2]))
        d = vertices[eye][front, :3] - centre[eye]
        return d / np.linalg.norm(d)

    rest = posed(animator, {})
    gaze = posed(animator, {"gaze_x": 0.2})
    curves = posed(animator, {"eyeLookOut_L": 0.2 / 0.44, "eyeLookIn_R": 0.2 / 0.44})
    for eye in centre:
        assert iris(gaze, eye)[0] > iris(rest, eye)[0] + 0.15  # toward +x
        assert np.allclose(iris(curves, eye), iris(gaze, eye), atol=1e-3)
    left_only = posed(animator, {"eyeLookUp_L": 1.0})
    assert iris(left_only, "eye_left")[1] > iris(rest, "eye_left")[1] + 0.3
    assert np.allclose(iris(left_only, "eye_right"), iris(rest, "eye_right"))


def test_blink_shuts_the_eyes() -> None:
    """Close up on the eyes: at blink 1 no pixel of eyeball (its blue iris, b > r, or its white
    sclera, b > 0.92 r, both bluer than skin and the grey lash line) shows between the lids, also while the eyes look
    up, down or aside or the face is surprised (eyeLook* and eyeWide move the lids; they
    yield to the blink: eyeLookUp held a sliver open, eyeLookDown pushed the upper lid down
    past the lower one)."""
    from mimika.plugins.gl.camera import CameraConfig, ViewConfig
    from mimika.plugins.gl.contact import Pose, contact_sheet

    config = NurbsAnimator.Config(model="ict", tessellation=96)
    animator = NurbsAnimator(config, BuildContext(registry=load_registry()))
    view = ViewConfig(camera=CameraConfig(distance=0.16, target=(0.0, 0.012, 0.05)), samples=0)
    shut = {"sil": 1.0, "blink": 1.0}
    poses = [Pose("open", {"sil": 1.0}), Pose("shut", shut), Pose("up", {**shut, "gaze_y": 0.3})]
    poses += [Pose("down", {**shut, "gaze_y": -0.3}), Pose("aside", {**shut, "gaze_x": 0.35})]
    poses += [Pose("surprised", {**shut, "surprise": 1.0})]
    sheet = np.asarray(contact_sheet(animator, poses, tile=256, columns=len(poses), view=view))
    r, b = sheet[:256, :, 0].astype(int), sheet[:256, :, 2].astype(int)
    eyeball = (b > r + 8) | ((b > 0.92 * r) & (r > 150))
    tiles = [eyeball[:, 256 * k : 256 * (k + 1)] for k in range(len(poses))]
    assert tiles[0].sum() > 1500
    assert max(int(t.sum()) for t in tiles[1:]) < 3


def test_the_lips_shut_for_pp_and_part_for_aa(model: HeadModel, tmp_path: Path) -> None:
    """Close up on the mouth, its inside, teeth and gums drawn pure green (the lips are red
    too): at PP no green pixel shows between the lips; at aa thousands do."""
    from dataclasses import replace

    from mimika.plugins.gl.camera import CameraConfig, ViewConfig
    from mimika.plugins.gl.contact import Pose, contact_sheet
    from mimika.plugins.nurbs.model import save_model

    green = (0.0, 1.0, 0.0)
    marked = []
    for part in model.parts:
        if part.name in ("mouth", "teeth", "gums"):
            texture = None if part.texture is None else part.texture.copy()
            if texture is not None:
                texture[..., :3] = (0, 255, 0)
            part = replace(part, color=green, texture=texture)
        marked.append(part)
    save_model(replace(model, parts=marked), tmp_path / "marked.npz")
    config = NurbsAnimator.Config(model=str(tmp_path / "marked.npz"), tessellation=96)
    animator = NurbsAnimator(config, BuildContext(registry=load_registry()))
    view = ViewConfig(camera=CameraConfig(distance=0.14, target=(0.0, -0.045, 0.06)), samples=0)
    poses = [Pose("aa", {"aa": 1.0}), Pose("PP", {"PP": 1.0}), Pose("PP, joy", {"PP": 1.0, "joy": 1.0})]
    sheet = np.asarray(contact_sheet(animator, poses, tile=256, columns=3, view=view)).astype(int)[:256]
    r, g, b = sheet[..., 0], sheet[..., 1], sheet[..., 2]
    inside = (g > 1.5 * r + 10) & (g > 1.5 * b + 10)
    opened, shut, smiling = inside[:, :256], inside[:, 256:512], inside[:, 512:]
    assert opened.sum() > 3000
    assert shut.sum() < 5 and smiling.sum() < 5


def test_weld_frames_summed_over_targets_match_the_posed_surface(animator: NurbsAnimator) -> None:
    """The weld's frames (the other surface's point and tangents at its rows) are kept per target
    and summed each frame; for any weights they equal the frame evaluated on the posed net."""
    rig = animator.rig
    assert rig is not None
    weights = np.random.default_rng(0).uniform(0.0, 1.0, len(rig.names))
    pose = rig.skin_pose(weights).copy()
    for (_, other, weld), (base, rows, frames) in zip(animator._welds, animator._weld_frames, strict=True):
        assert 0 < len(rows) < len(rig.names)  # only the targets that reach the seam
        direct = weld.frame(rig.net(pose, other))
        summed = (base + weights[rows] @ frames).reshape(direct.shape)
        assert np.allclose(summed, direct, atol=1e-9)
        assert not np.allclose(summed, base.reshape(direct.shape), atol=1e-5)  # the pose moved it
