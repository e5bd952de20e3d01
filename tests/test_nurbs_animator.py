"""The `nurbs` animator on the classic 748-point head (`model: classic`): contract with the
renderer, channels that move the right things. The fitted default head has its own tests
(test_fitted_head.py, test_head_behaviour.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from mimika.pipeline.channels import ALL_CHANNELS
from mimika.pipeline.errors import ConfigError
from mimika.pipeline.plugins import load_registry
from mimika.pipeline.scene import VERTEX_FLOATS
from mimika.pipeline.stages import BuildContext
from mimika.pipeline.track import FaceTrack
from mimika.plugins.nurbs.animator import NurbsAnimator
from mimika.plugins.nurbs.blend import midpoint_blend_reference


@pytest.fixture(scope="module")
def animator() -> NurbsAnimator:
    return NurbsAnimator(
        NurbsAnimator.Config(model="classic", tessellation=48, detail="uniform"),
        BuildContext(registry=load_registry()),
    )  # the paper's grid (tests/test_nurbs_detail.py has the adaptive one)


def track_with(values: dict[str, float], at: float = 1.0) -> FaceTrack:
    track = FaceTrack(ALL_CHANNELS)
    for name, value in values.items():
        track.add_key(name, 0.0, 0.0)
        track.add_key(name, at, value)
    return track


def part_vertices(animator: NurbsAnimator, mesh, name: str) -> np.ndarray:
    names = [p.name for p in animator.topology()]
    return mesh.vertices[names.index(name)]


def lip_opening(animator: NurbsAnimator, mesh) -> float:
    n = animator.config.tessellation
    grid = part_vertices(animator, mesh, "head").reshape(n, n, 6)
    rows = np.linspace(0, 1, n) <= animator.model.info["lip_share"]
    return float(grid[0, rows, 1].min() - grid[n // 2, rows, 1].max())


def test_mesh_matches_topology(animator: NurbsAnimator) -> None:
    topology = animator.topology()
    assert [p.name for p in topology][:3] == ["head", "eye_left", "eye_right"]
    mesh = animator.mesh_at(0.0)
    assert len(mesh.vertices) == len(topology)
    assert mesh.model.dtype == np.float32 and mesh.model.shape == (4, 4)
    for part, vertices in zip(topology, mesh.vertices, strict=False):
        assert vertices.dtype == np.float32 and vertices.shape == (part.vertex_count, VERTEX_FLOATS)
        assert part.indices.dtype == np.uint32 and part.indices.shape[1] == 3
        assert part.indices.max() < part.vertex_count
        assert part.uv.dtype == np.float32 and part.uv.shape == (part.vertex_count, 2)
        if part.texture is not None:
            assert part.texture.dtype == np.uint8 and part.texture.ndim == 3 and part.texture.shape[2] == 3
        np.testing.assert_allclose(np.linalg.norm(vertices[:, 3:], axis=1), 1.0, atol=1e-4)
    head = mesh.vertices[0][:, 1]
    assert 0.2 < head.max() - head.min() < 0.4  # a head (and neck) about 0.25 units tall


def test_without_a_track_the_pose_is_neutral() -> None:
    a = NurbsAnimator(NurbsAnimator.Config(model="classic", tessellation=32, detail="uniform"))
    want = a.model.head.surface().tessellator(32, 32).evaluate()
    np.testing.assert_array_equal(a.mesh_at(3.0).vertices[0], want)
    np.testing.assert_array_equal(a.mesh_at(3.0).model, np.eye(4, dtype=np.float32))


def test_visemes_from_the_track_open_and_close_the_mouth() -> None:
    a = NurbsAnimator(NurbsAnimator.Config(model="classic", tessellation=64, detail="uniform"))
    a.bind(track_with({"aa": 1.0}))
    closed_at_start = lip_opening(a, a.mesh_at(0.0))
    assert lip_opening(a, a.mesh_at(1.0)) > closed_at_start + 0.012
    assert lip_opening(a, a.mesh_at(0.5)) == pytest.approx(
        (lip_opening(a, a.mesh_at(0.0)) + lip_opening(a, a.mesh_at(1.0))) / 2, abs=2e-3
    )
    a.bind(track_with({"PP": 1.0, "joy": 1.0}))
    assert lip_opening(a, a.mesh_at(1.0)) <= 0.0  # lip closure wins over the smile


def test_closure_keeps_the_lips_of_pp_under_a_smile(animator: NurbsAnimator) -> None:
    lips = animator.model.regions["lips"]
    pp = animator.pose({"PP": 1.0}).reshape(-1, 3)[lips]
    both = animator.pose({"PP": 1.0, "joy": 1.0}).reshape(-1, 3)[lips]
    np.testing.assert_allclose(both, pp, atol=1e-12)
    cheeks = animator.model.regions["cheeks"]
    assert (
        np.abs(
            animator.pose({"PP": 1.0, "joy": 1.0}).reshape(-1, 3)[cheeks]
            - animator.base.reshape(-1, 3)[cheeks]
        ).max()
        > 1e-3
    )


def test_midpoint_blending_follows_definition_3() -> None:
    a = NurbsAnimator(
        NurbsAnimator.Config(model="classic", tessellation=16, blend="midpoint", detail="uniform")
    )
    weights = {"aa": 0.7, "ou": 0.2, "joy": 0.6}
    got = a.pose(weights).reshape(-1, 3)
    base = a.base.reshape(-1, 3)
    nets = []
    for name in ("aa", "ou", "joy"):  # aa is the strongest viseme: the dominant surface
        t = a.model.targets[name]
        net = base.copy()
        net[t.index] += weights[name] * t.delta
        nets.append(net.tolist())
    np.testing.assert_allclose(got, np.array(midpoint_blend_reference(nets)), atol=1e-12)
    assert np.allclose(a.pose({}), a.base)


def test_blink_closes_the_lids_over_the_eye(animator: NurbsAnimator) -> None:
    def lid_gap(mesh) -> float:
        upper = part_vertices(animator, mesh, "lid_upper_left")[:, 1].min()
        lower = part_vertices(animator, mesh, "lid_lower_left")[:, 1].max()
        return float(upper - lower)

    animator.bind(track_with({"blink": 1.0}))
    assert lid_gap(animator.mesh_at(0.0)) > 0.006  # open: the iris shows between the margins
    assert lid_gap(animator.mesh_at(1.0)) < 0.0  # closed: the margins overlap
    animator.bind(track_with({"surprise": 1.0}))
    assert lid_gap(animator.mesh_at(1.0)) > lid_gap(animator.mesh_at(0.0)) + 0.001  # eyes widen


def test_gaze_turns_the_eyes_and_head_sway_moves_the_model_matrix(animator: NurbsAnimator) -> None:
    animator.bind(track_with({"gaze_x": 0.3, "head_yaw": 0.2, "head_pitch": 0.1}))
    rest, moved = animator.mesh_at(0.0), animator.mesh_at(1.0)
    eye_rest, eye_moved = (
        part_vertices(animator, rest, "eye_left"),
        part_vertices(animator, moved, "eye_left"),
    )
    pupil = np.argmax(eye_rest[:, 2])  # the vertex looking straight ahead at rest
    assert eye_moved[pupil, 0] > eye_rest[pupil, 0] + 0.002  # gaze_x > 0 turns the eye toward +x
    m = moved.model
    np.testing.assert_allclose(m[:3, :3] @ m[:3, :3].T, np.eye(3), atol=1e-6)
    nose = m[:3, :3] @ np.array([0.0, 0.0, 1.0])
    assert nose[0] > 0.1 and nose[1] > 0.05  # yaw turns the face toward +x, pitch lifts it
    np.testing.assert_array_equal(moved.vertices[0], rest.vertices[0])  # sway is not in the vertices


def test_breath_moves_only_the_neck(animator: NurbsAnimator) -> None:
    moved = animator.pose({"breath": 1.0}) - animator.base
    rows = np.abs(moved).max(axis=(0, 2))
    assert rows[-1] > 5e-4 and rows[: len(rows) // 2].max() == 0.0


def test_photo_texture_is_projected_onto_the_face(tmp_path: Path) -> None:
    photo = np.zeros((64, 48, 3), np.uint8)
    photo[:, :24] = (255, 0, 0)  # left half of the picture red, right half blue
    photo[:, 24:] = (0, 0, 255)
    path = tmp_path / "face.png"
    Image.fromarray(photo).save(path)
    a = NurbsAnimator(
        NurbsAnimator.Config(tessellation=32, texture="face.png"), BuildContext(base_dir=tmp_path)
    )
    head = a.topology()[0]
    assert head.texture.shape == (64, 48, 3)
    neutral = a.mesh_at(0.0).vertices[0]
    front = neutral[:, 2] > 0.05
    viewer_left = front & (neutral[:, 0] < -0.02)  # x < 0 is the viewer's left
    assert np.all(head.uv[viewer_left, 0] < 0.5) and np.all(head.uv[front & (neutral[:, 0] > 0.02), 0] > 0.5)
    with pytest.raises(ConfigError, match="does not exist"):
        NurbsAnimator(NurbsAnimator.Config(texture="missing.png"), BuildContext(base_dir=tmp_path))


def test_unknown_model_and_bad_config_are_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="unknown face model 'noggin'"):
        NurbsAnimator(
            NurbsAnimator.Config(model="noggin"), BuildContext(registry=load_registry(), base_dir=tmp_path)
        )
    with pytest.raises(ConfigError, match="does not exist"):
        NurbsAnimator(NurbsAnimator.Config(model="other.npz"), BuildContext(base_dir=tmp_path))
    with pytest.raises(ValueError):
        NurbsAnimator.Config(tessellation=2)
    with pytest.raises(ValueError):
        NurbsAnimator.Config(blend="average")


def test_a_third_party_head_registers_through_the_hook(tmp_path: Path) -> None:
    import shutil
    import types

    from mimika.pipeline.hookspecs import hookimpl
    from mimika.plugins.nurbs.model import classic_model_path

    copy = tmp_path / "other.npz"
    shutil.copy(classic_model_path(), copy)
    plugin = types.ModuleType("myheads")

    @hookimpl
    def mimika_face_models(register) -> None:
        register("other", str(copy))

    plugin.mimika_face_models = mimika_face_models
    registry = load_registry(extra_plugins=[("myheads", plugin)])
    assert registry.get("face_model", "other").plugin == "myheads"
    a = NurbsAnimator(
        NurbsAnimator.Config(model="other", tessellation=16, detail="uniform"),
        BuildContext(registry=registry),
    )
    assert a.topology()[0].vertex_count == 256


def test_lower_teeth_follow_the_jaw(animator: NurbsAnimator) -> None:
    assert animator.jaw_degrees({"aa": 1.0}) > animator.jaw_degrees({"ih": 1.0}) > 0.0
    assert animator.jaw_degrees({"PP": 1.0, "surprise": 1.0}) == 0.0  # closure holds the jaw shut
    animator.bind(track_with({"aa": 1.0}))
    rest = part_vertices(animator, animator.mesh_at(0.0), "teeth_lower")
    open_ = part_vertices(animator, animator.mesh_at(1.0), "teeth_lower")
    assert open_[:, 1].mean() < rest[:, 1].mean() - 0.005
    upper_open = part_vertices(animator, animator.mesh_at(1.0), "teeth")
    upper_rest = part_vertices(animator, animator.mesh_at(0.0), "teeth")
    np.testing.assert_array_equal(upper_open, upper_rest)  # the upper teeth stay with the skull


def test_still_parts_are_handed_back_frozen_and_unchanged(animator: NurbsAnimator) -> None:
    """Eyes, lids and jaw are evaluated only when they move; the renderer skips uploading the
    same read-only array, so it must really be the same pose."""
    animator.bind(track_with({"gaze_x": 0.3}, at=1.0))
    first, again, moved = animator.mesh_at(2.0), animator.mesh_at(3.0), animator.mesh_at(0.5)
    eye = [p.name for p in animator.topology()].index("eye_left")
    assert again.vertices[eye] is first.vertices[eye] and not first.vertices[eye].flags.writeable
    assert moved.vertices[eye] is not first.vertices[eye]
    assert not np.array_equal(moved.vertices[eye], first.vertices[eye])
    head = [p.name for p in animator.topology()].index("head")
    assert again.vertices[head] is not first.vertices[head]  # the head is evaluated every frame
