"""The built-in head: the paper's layout, outward normals, a closed seam, regional targets, lips that meet."""

from __future__ import annotations

import sys
from pathlib import Path

import budgets
import numpy as np
import pytest

from mimika.pipeline.channels import VISEMES
from mimika.pipeline.emotions import EMOTIONS
from mimika.pipeline.plugins import load_registry
from mimika.plugins.nurbs.model import HeadModel, classic_model_path, load_model

pytestmark = budgets.RENDER

ROOT = Path(__file__).resolve().parents[1]
CENTRE = np.array([0.0, -0.04, -0.02])  # the head is star-shaped from here (tools/build_head.py)


@pytest.fixture(scope="module")
def model() -> HeadModel:
    return load_model(classic_model_path())


def posed_gap(model: HeadModel, names: list[str], nu: int = 97, nv: int = 193) -> float:
    """Opening at the centre of the mouth: the upper lip's lowest vertex above the lower lip's highest
    (<= 0 when the lips touch or press into each other)."""
    head = model.head
    net = head.control.copy().reshape(-1, 3)
    for name in names:
        t = model.targets[name]
        net[t.index] += t.delta
    tess = head.surface(net.reshape(head.control.shape)).tessellate(nu, nv)
    rows = np.linspace(0, 1, nv) <= model.info["lip_share"]
    upper, lower = tess.points[0, rows], tess.points[nu // 2, rows]
    return float(upper[:, 1].min() - lower[:, 1].max())


def test_registered_through_the_face_model_hook() -> None:
    registry = load_registry()
    assert registry.get("face_model", "head").plugin == "nurbs"
    assert registry.get("animator", "nurbs").plugin == "nurbs"


def test_the_papers_layout(model: HeadModel) -> None:
    head = model.head
    n, m = head.control.shape[:2]
    assert 700 <= n * m <= 800 and head.closed_u  # about 750 control points, u closed round the mouth
    names = {p.name for p in model.parts}
    assert {"head", "eye_left", "eye_right", "mouth_cavity"} <= names
    assert sum(p.kind == "lid" for p in model.parts) == 4
    # v starts inside the mouth (behind the lips) and ends at the base of the neck
    first_row, last_row = head.control[:, 0], head.control[:, -1]
    assert first_row[:, 2].mean() < model.info["mouth"][2] - 0.01
    assert np.allclose(last_row[:, 1], model.info["neck_base"], atol=0.01)


def test_normals_point_outward(model: HeadModel) -> None:
    tess = model.head.surface().tessellate(80, 80)
    v = np.linspace(0, 1, 80)
    face = v > model.info["lip_share"] + 0.02  # the lips fold inward by design; the rest is star-shaped
    outward = np.einsum("ijk,ijk->ij", tess.normals, tess.points - CENTRE)[:, face]
    assert (outward > 0).mean() > 0.99
    for eye in ("eye_left", "eye_right"):
        part = model.part(eye)
        t = part.surface().tessellate(20, 14)
        assert np.all(np.einsum("ijk,ijk->ij", t.normals, t.points - np.asarray(part.params["centre"])) > 0)


def test_the_closed_seam_has_no_crack(model: HeadModel) -> None:
    nu, nv = 64, 48
    vertices = model.head.surface().tessellator(nu, nv).evaluate().reshape(nu, nv, 6)
    assert np.array_equal(vertices[0], vertices[-1])
    # weld the seam column and count edges: every edge off the two rings is shared by two triangles
    from mimika.plugins.nurbs.surface import grid_indices

    ids = np.arange(nu * nv).reshape(nu, nv)
    ids[-1] = ids[0]
    tri = ids.ravel()[grid_indices(nu, nv)]
    edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    boundary = 2 * (nu - 1)  # the ring inside the mouth and the ring at the neck
    assert (counts == 1).sum() == boundary and counts.max() == 2


def test_all_visemes_and_emotions_have_targets(model: HeadModel) -> None:
    assert set(VISEMES) | set(EMOTIONS) <= set(model.targets)
    assert len(model.targets["sil"].index) == 0 and len(model.targets["neutral"].index) == 0
    for name in ("aa", "PP", "ou", "joy", "anger", "surprise"):
        assert 0 < len(model.targets[name].index) < model.head.control[..., 0].size


def test_every_target_moves_only_its_regions(model: HeadModel) -> None:
    for target in model.targets.values():
        allowed = np.concatenate([model.regions[r] for r in target.regions]) if target.regions else []
        assert set(target.index.tolist()) <= set(np.asarray(allowed).tolist()), target.name
    brows = set(model.regions["brows"].tolist())
    assert not brows & set(model.targets["aa"].index.tolist())  # speech leaves the brows alone
    assert brows & set(model.targets["surprise"].index.tolist())
    assert set(model.regions["lips"].tolist()).isdisjoint(model.regions["brows"].tolist())


def test_lips_meet_for_pp_and_ff_and_part_for_open_vowels(model: HeadModel) -> None:
    neutral = posed_gap(model, [])
    assert 0 < neutral < 2e-3  # a closed mouth at rest: the lip line is a slit
    assert posed_gap(model, ["PP"]) <= 0.0
    assert posed_gap(model, ["FF"]) <= 0.0
    assert posed_gap(model, ["aa"]) > 0.015
    assert posed_gap(model, ["oh"]) > 0.008


def test_eyes_have_iris_and_pupil(model: HeadModel) -> None:
    eye = model.part("eye_left")
    tex = eye.texture
    assert tex is not None and tex.dtype == np.uint8
    # the vertex looking straight ahead (+z) is the pupil: dark; one at the side is white
    t = eye.surface().tessellate(65, 65)
    d = (t.points - np.asarray(eye.params["centre"])).reshape(-1, 3)
    front, side = np.argmax(d[:, 2]), np.argmax(d[:, 1])
    h, w = tex.shape[:2]
    for index, check in ((front, lambda c: c.max() < 60), (side, lambda c: c.min() > 200)):
        u, v = t.uv[index]
        assert check(tex[round((1 - v) * (h - 1)), round(u * (w - 1))].astype(int))


def test_head_texture_has_skin_lips_and_a_dark_mouth_inside(model: HeadModel) -> None:
    tex = model.head.texture.astype(int)
    h, w = tex.shape[:2]
    share = model.info["lip_share"]
    row = lambda v: round((1 - v) * (h - 1))  # noqa: E731
    inside, lips, skin = tex[row(0.0), w // 4], tex[row(share * 0.85), w // 4], tex[row(0.4), w // 2]
    assert inside.max() < 70
    assert lips[0] > lips[1] + 40  # red
    assert skin[0] > 180 and skin[0] > skin[2]


def test_build_is_reproducible(model: HeadModel, tmp_path: Path) -> None:
    sys.path.insert(0, str(ROOT / "tools"))
    try:
        import build_head
    finally:
        sys.path.remove(str(ROOT / "tools"))
    out = tmp_path / "head.npz"
    assert build_head.main(["--out", str(out)]) == 0
    rebuilt = load_model(out)
    np.testing.assert_allclose(rebuilt.head.control, model.head.control, atol=1e-9)
    assert set(rebuilt.targets) == set(model.targets)
    for name, t in model.targets.items():
        assert np.array_equal(rebuilt.targets[name].index, t.index)


def test_a_broken_model_file_is_a_config_error(tmp_path: Path) -> None:
    from mimika.pipeline.errors import ConfigError

    with pytest.raises(ConfigError, match="does not exist"):
        load_model(tmp_path / "missing.npz")
    bad = tmp_path / "bad.npz"
    np.savez(bad, meta=np.array('{"format": "other"}'))
    with pytest.raises(ConfigError, match="format"):
        load_model(bad)
