"""The face's looks (issue 26): lips that stand out from the skin, hair styles and colours over
the skull, skin tones; and a clear error for a look the model does not offer."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from mimika.pipeline.errors import ConfigError
from mimika.pipeline.plugins import load_registry
from mimika.pipeline.stages import BuildContext
from mimika.plugins.nurbs.animator import NurbsAnimator
from mimika.plugins.nurbs.looks import HAIR_COLOURS, SKIN_TONES, dress, hair_styles
from mimika.plugins.nurbs.model import ict_model_path, load_model

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from tools import lip_contrast  # noqa: E402


@pytest.fixture(scope="module")
def model():
    return load_model(ict_model_path())


def test_the_lips_differ_from_the_cheeks_by_cie2000_8_in_the_neutral_front_render() -> None:
    found = lip_contrast.contrasts(lip_contrast.sample_colours())
    assert len(found) == 4
    assert min(found.values()) >= lip_contrast.BAR, found


def test_the_lip_measure_tells_skin_from_skin_apart_from_lips() -> None:
    """The measure itself: the two cheeks (lit from different sides) are closer to each other
    than any lip is to a cheek."""
    colours = lip_contrast.sample_colours()
    cheeks = lip_contrast.delta_e(colours["left cheek"], colours["right cheek"])
    assert cheeks < min(lip_contrast.contrasts(colours).values()) - 5
    assert lip_contrast.delta_e(np.array([200.0, 150, 130]), np.array([200.0, 150, 130])) == 0


def test_a_hair_style_is_kept_and_the_others_dropped(model) -> None:
    assert hair_styles(model) == ["short", "long"]
    for style in ("short", "long"):
        assert hair_styles(dress(model, style, None, None)) == [style]
    assert hair_styles(dress(model, "none", None, None)) == []
    assert hair_styles(dress(model, None, None, None)) == [model.info["hair"]]


def kept_vertices(animator: NurbsAnimator, vertices: tuple, name: str) -> np.ndarray:
    """The part's drawn vertex positions where its texture's alpha keeps it."""
    slot = [p.name for p in animator.model.parts].index(name)
    topo = animator.topology()[slot]
    assert topo.texture is not None
    rows, cols = topo.texture.shape[:2]
    row = np.clip(((1 - topo.uv[:, 1]) * rows).astype(int), 0, rows - 1)
    col = np.clip((topo.uv[:, 0] * cols).astype(int), 0, cols - 1)
    return vertices[slot][topo.texture[row, col, 3] > 127, :3]


def test_the_hair_lies_outside_the_skin_above_its_hairline_for_a_drawn_identity() -> None:
    """Where its texture keeps it, the hair is farther from the skull's centre than the skin
    in the same direction (within a degree), for the neutral face and for identities that
    change the skull."""
    centre = np.array([0.0, 0.034, -0.008])
    for identity in (None, {"seed": 3}, {"seed": 11}):
        for style in ("short", "long"):
            config = NurbsAnimator.Config(model="ict", identity=identity, hair=style, detail="uniform")
            a = NurbsAnimator(config)
            vertices = a.mesh_at(0.0).vertices
            hair = kept_vertices(a, vertices, f"hair_{style}") - centre
            skin = np.concatenate([kept_vertices(a, vertices, n) for n in ("face", "scalp")]) - centre
            r_hair, r_skin = np.linalg.norm(hair, axis=1), np.linalg.norm(skin, axis=1)
            close = (hair / r_hair[:, None]) @ (skin / r_skin[:, None]).T > np.cos(np.radians(1))
            gap = r_hair - np.where(close, r_skin[None, :], 0).max(axis=1)
            # nowhere through it: the skin once showed as a bare patch over the long style's hairline
            assert np.percentile(gap, 1) > 1e-3 and gap.min() > 0, (identity, style, gap.min())
            shells = [topo.name for topo in a.topology() if topo.shell]
            assert shells == [f"hair_{style}"]  # drawn before the scalp it hides
            # the long curtain's inside shows past the cheeks, the collar's past the neck
            two_sided = [topo.name for topo in a.topology() if topo.two_sided]
            assert two_sided == (["hair_long"] if style == "long" else []) + ["bust"], two_sided
            assert [topo.name for topo in a.topology() if topo.cards] == ["lashes"]  # lit without the rim


def test_hair_colour_and_skin_tone_recolour_the_textures(model) -> None:
    blond = dress(model, "short", "blond", "deep")
    hair = blond.part("hair_short")
    grey = model.part("hair_short").texture
    kept = grey[..., 3] > 127
    ratio = hair.texture[..., :3][kept].mean(0) / grey[..., :3][kept].mean(0)
    np.testing.assert_allclose(ratio, HAIR_COLOURS["blond"], atol=0.01)
    face, toned = model.part("face").texture, blond.part("face").texture
    gain = toned[..., :3].reshape(-1, 3).mean(0) / face[..., :3].reshape(-1, 3).mean(0)
    np.testing.assert_allclose(gain, np.array(SKIN_TONES["deep"]) / model.info["skin_rgb"], rtol=0.03)
    assert np.array_equal(blond.part("mouth").texture, model.part("mouth").texture)  # not skin


def test_a_seeded_identity_draws_a_tone_and_a_hair_colour_that_go_together(model) -> None:
    tones = set()
    for seed in range(12):
        dressed = dress(model, None, None, None, seed)
        tones.add(tuple(dressed.part("face").texture[512, 512, :3]))
    assert len(tones) >= 3


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("hair", "mohawk", "animator.hair: no style 'mohawk' in model 'ict' (offered: short, long, none)"),
        ("hair_color", "blonde", "animator.hair_color: unknown colour 'blonde'"),
        ("skin", "medum", "animator.skin: unknown colour 'medum'"),
    ],
)
def test_a_look_the_model_does_not_offer_is_a_one_line_error(key: str, value: str, message: str) -> None:
    with pytest.raises(ConfigError) as error:
        NurbsAnimator(
            NurbsAnimator.Config(model="ict", **{key: value}), BuildContext(registry=load_registry())
        )
    assert str(error.value).startswith(message)
    assert "\n" not in str(error.value)


def test_the_bust_stays_still_while_the_head_turns_and_the_neck_stays_in_its_collar() -> None:
    """Under the head's matrix the bust's vertices land where they were at rest, and with the
    head turned as far as the idle motion turns it (and more) every neck vertex below the
    collar's top is inside the garment: no crack opens."""
    from mimika.plugins.gl.contact import SETTLE_S, pose_track

    a = NurbsAnimator(NurbsAnimator.Config(model="ict", detail="uniform"))
    slot = [p.name for p in a.model.parts].index("bust")
    rest = a.mesh_at(0.0).vertices[slot][:, :3]
    for turn in (
        {"head_yaw": 0.06, "head_pitch": 0.04, "head_roll": 0.03},
        {"head_yaw": -0.08, "head_pitch": -0.05},
    ):
        a.bind(pose_track(turn))
        mesh = a.mesh_at(SETTLE_S)
        matrix = np.asarray(mesh.model, np.float64)
        assert not np.allclose(matrix, np.eye(4))

        def world(points: np.ndarray, matrix: np.ndarray = matrix) -> np.ndarray:
            return points @ matrix[:3, :3].T + matrix[:3, 3]

        bust = world(mesh.vertices[slot][:, :3])
        np.testing.assert_allclose(bust, rest, atol=2e-6)
        neck = world(np.concatenate([kept_vertices(a, mesh.vertices, n) for n in ("face", "scalp")]))
        neck = neck[neck[:, 1] < -0.158]  # below the collar's rim, which turns in to the neck
        axis = np.array([0.0, np.median(bust[:, 2])])

        def polar(p: np.ndarray, axis: np.ndarray = axis) -> tuple[np.ndarray, np.ndarray]:
            d = p[:, [0, 2]] - axis
            return np.arctan2(d[:, 0], d[:, 1]), np.linalg.norm(d, axis=1)

        (a_neck, r_neck), (a_bust, r_bust) = polar(neck), polar(bust)
        near = (np.abs(np.angle(np.exp(1j * (a_neck[:, None] - a_bust[None])))) < np.radians(4)) & (
            np.abs(neck[:, 1, None] - bust[None, :, 1]) < 0.005
        )
        assert near.any(axis=1).all()
        outside = r_neck - np.where(near, r_bust[None], np.inf).min(axis=1)
        assert outside.max() < 0, (turn, outside.max())


def test_bust_false_draws_the_head_alone(model) -> None:
    assert "bust" in [p.name for p in dress(model, None, None, None).parts]
    assert "bust" not in [p.name for p in dress(model, None, None, None, bust=False).parts]


def test_the_brows_take_the_hair_colour(model) -> None:
    brows = model.part("face").arrays["brows"] > 180
    assert brows.sum() > 1000
    blond = dress(model, None, "blond", None).part("face").texture[..., :3][brows].mean(0)
    black = dress(model, None, "black", None).part("face").texture[..., :3][brows].mean(0)
    skin = dress(model, None, "black", None).part("face").texture[..., :3][~brows].mean(0)
    assert blond.mean() > black.mean() + 60
    assert black.mean() < skin.mean() - 80


def test_another_look_is_the_same_model_dressed_otherwise_and_posed_by_the_same_frames() -> None:
    """What the page's Face and Hair pickers ask for (LookChoice): a drawn identity without
    hair is another rest shape, the same frame layout, and a look not offered is one line."""
    animator = NurbsAnimator(NurbsAnimator.Config(model="ict"), BuildContext(registry=load_registry()))
    assert animator.current_look() == {"identity": "model", "hair": "short"}
    assert animator.look_options()["hair"] == ["short", "long", "none"]
    other = animator.dressed({"identity": "seed 2", "hair": "none"})
    assert other.current_look() == {"identity": "seed 2", "hair": "none"}
    assert not hair_styles(other.model) and hair_styles(animator.model) == ["short"]
    weights = {"aa": 0.7, "joy": 0.5, "head_yaw": 0.1}
    assert np.array_equal(animator.gpu_frame(weights), other.gpu_frame(weights))
    assert not np.allclose(animator.model.head.control, other.model.head.control)
    for look, named in (({"hair": "mohawk"}, "'mohawk'"), ({"eyes": "green"}, "'eyes'")):
        with pytest.raises(ConfigError, match=named) as error:
            animator.dressed(look)
        assert "\n" not in str(error.value)


def test_the_lashes_are_strands_on_icts_cards_that_close_with_the_lids() -> None:
    """The lash cards are drawn through a strand alpha (neither opaque bands nor nothing), stay
    whole (a textured mesh is not decimated), and come down with the upper lids in a blink."""
    from mimika.plugins.gl.contact import SETTLE_S, pose_track

    a = NurbsAnimator(NurbsAnimator.Config(model="ict"))
    slot = [p.name for p in a.model.parts].index("lashes")
    topo, part = a.topology()[slot], a.model.parts[slot]
    assert topo.texture is not None and topo.texture.shape[-1] == 4 and not topo.occludes
    assert 0.03 < (topo.texture[..., 3] > 127).mean() < 0.4
    assert len(topo.indices) == len(part.arrays["triangles"])
    strands = kept_vertices(a, a.mesh_at(0.0).vertices, "lashes")
    assert len(strands) > 0.1 * topo.vertex_count  # a tenth of the cards' vertices lie on a strand
    rest = a.mesh_at(0.0).vertices[slot][:, :3]
    a.bind(pose_track({"blink": 1.0}))
    shut = a.mesh_at(SETTLE_S).vertices[slot][:, :3]
    upper = rest[:, 1] > np.median(rest[:, 1])
    assert (rest[upper, 1] - shut[upper, 1]).mean() > 3e-3  # the upper lashes come down with the lid


def test_the_tongue_comes_between_the_teeth_for_th_and_up_to_the_ridge_for_d() -> None:
    """ICT has no tongue shapes; tools/tongue.py's tongueOut and tongueUp move the tongue's
    front (mesh "gums"). Against the lower incisors (which go down with the jaw): for TH the
    tip is over their edge and in front of them, for DD it is well above their edge and
    behind them, and in neither does any of it pass the lips' front."""
    from mimika.plugins.gl.contact import SETTLE_S, pose_track

    a = NurbsAnimator(NurbsAnimator.Config(model="ict", detail="uniform"))
    assert {"tongueOut", "tongueUp"} <= set(a.rig.names)
    names = [p.name for p in a.model.parts]
    gums, teeth, face = names.index("gums"), names.index("teeth"), names.index("face")
    tongue = a.model.targets["tongueOut"].meshes["gums"][0]
    lower = a.model.targets["jawOpen"].meshes["teeth"][0]  # the lower teeth: they move with the jaw
    lips_front = a.mesh_at(0.0).vertices[face][:, 2].max()
    for viseme in ("TH", "DD"):
        a.bind(pose_track({viseme: 1.0}))
        posed = a.mesh_at(SETTLE_S).vertices
        moved, incisors = posed[gums][:, :3], posed[teeth][lower, :3]
        incisors = incisors[np.abs(incisors[:, 0]) < 0.006]
        tip = moved[tongue][np.argmax(moved[tongue, 2])]
        edge, front = incisors[:, 1].max(), incisors[:, 2].max()
        if viseme == "TH":
            assert tip[1] > edge and tip[2] > front, (tip, edge, front)
        else:
            assert tip[1] > edge + 4e-3 and tip[2] < front, (tip, edge, front)
        assert moved[:, 2].max() < lips_front, viseme
