"""The shared scene: textures, background images, lights and camera all change the picture
the way they say."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from PIL import Image

from mimika.pipeline.api import near_alpha
from mimika.pipeline.errors import ConfigError
from mimika.plugins.gl.camera import CameraConfig, LightConfig, LightsConfig, ViewConfig
from mimika.plugins.gl.offscreen import Offscreen
from mimika.plugins.gl.shapes import sphere_mesh, uv_sphere_topology
from mimika.plugins.gl.targets import is_software

ROWS = 32
SIZE = (64, 64)


def render(parts=None, mesh=None, **view) -> np.ndarray:
    view.setdefault("camera", CameraConfig(distance=0.5))
    offscreen = Offscreen(parts or (uv_sphere_topology(ROWS, ROWS),), ViewConfig(size=SIZE, **view))
    try:
        return offscreen.image(mesh or sphere_mesh(ROWS, ROWS)).astype(int)
    finally:
        offscreen.release()


def test_texture_colours_the_part():
    texture = np.zeros((8, 16, 3), np.uint8)
    texture[:4] = (230, 30, 30)  # top rows of the image: v near 1
    texture[4:] = (30, 30, 230)
    part = dataclasses.replace(uv_sphere_topology(ROWS, ROWS), texture=texture)
    image = render((part,), background=(0, 0, 0))
    # the sphere's v runs from the top (v=0) down: image rows top first land at v=1, the bottom
    upper, lower = image[20, 32], image[44, 32]
    assert upper[2] > upper[0] + 40 and lower[0] > lower[2] + 40


def test_an_rgba_texture_trims_the_part_where_its_alpha_is_zero():
    texture = np.full((8, 16, 4), 200, np.uint8)
    texture[:4, :, 3] = 0  # the image's top rows (v near 1, the sphere's lower half) cut away
    part = dataclasses.replace(uv_sphere_topology(ROWS, ROWS), texture=texture)
    plain = dataclasses.replace(part, texture=texture[..., :3].copy())
    image, whole = render((part,), background=(0, 0, 0)), render((plain,), background=(0, 0, 0))
    assert whole[44, 32].max() > 40 and whole[20, 32].max() > 40
    assert image[20, 32].max() > 40  # the kept half is drawn
    assert image[44, 32].max() <= 3  # the trimmed half shows the background (culled inside)


def test_a_two_sided_part_shows_its_inside_through_a_cut():
    """Through a cut, a two-sided part (PartTopology.two_sided: a long style's curtain) shows
    its far inside where a one-sided one shows the background, shaded by the surface round it
    (darker than the outside facing the same way)."""
    texture = np.full((8, 16, 4), 200, np.uint8)
    texture[:, 4:12, 3] = 0  # the half that faces the camera cut away
    sphere = dataclasses.replace(uv_sphere_topology(ROWS, ROWS), texture=texture[..., :3].copy())
    part = dataclasses.replace(sphere, texture=texture, two_sided=True)
    inside = render((part,), background=(0, 0, 0))[32, 22:43].sum(-1)
    one_sided = render((dataclasses.replace(part, two_sided=False),), background=(0, 0, 0))[32, 22:43]
    outside = render((sphere,), background=(0, 0, 0))[32, 22:43].sum(-1)
    assert one_sided.max() <= 3 and inside.min() > 150  # the inside shows through the cut
    assert (inside < outside - 100).all(), (inside, outside)


def test_strands_blend_their_coverage_over_what_lies_behind():
    """PartTopology.strands (the lashes): alpha is how much of a pixel the strands cover, blended
    over the parts behind (drawn first whatever the order) and hiding none of them; a trimmed
    surface with the same alpha is cut away there."""
    texture = np.zeros((8, 16, 4), np.uint8)
    texture[..., 3] = 80  # under 1/2: an alpha test drops it all; 80 * 1.5 / 255 of each pixel covered
    small = dataclasses.replace(uv_sphere_topology(ROWS, ROWS, name="veil"), texture=texture)
    head = uv_sphere_topology(ROWS, ROWS, color=(0.9, 0.1, 0.1))
    mesh = sphere_mesh(ROWS, ROWS)
    veil = mesh.vertices[0].copy()
    veil[:, :3] *= 1.2  # round the head, in front of it
    both = type(mesh)(vertices=(veil, mesh.vertices[0]))
    alone = render((head,), mesh, background=(0, 0, 0))
    trimmed = render((small, head), both, background=(0, 0, 0))
    blended = render((dataclasses.replace(small, strands=True), head), both, background=(0, 0, 0))
    assert np.abs(trimmed - alone).max() <= 3  # cut away: the head as if alone
    centre = blended[32, 32]
    assert alone[32, 32, 0] > 60 and 0.4 < centre[0] / alone[32, 32, 0] < 0.75  # darkened, seen through
    rim = (alone.max(axis=2) == 0) & (trimmed.max(axis=2) == 0) & (blended.max(axis=2) > 0)
    assert rim.sum() > 20  # round the head, over the background: the veil alone
    assert 0 < blended[rim].max() < 0.6 * 255  # faint there, as its coverage is


def test_strands_at_full_coverage_are_drawn_opaque():
    """A strands part (the hair at its hairline) where its alpha is full hides what lies
    behind as a plain surface does, other strands too, and blends only where it thins."""
    texture = np.full((8, 16, 4), 200, np.uint8)
    texture[4:, :, 3] = 255  # the image's bottom rows (v near 0, the sphere's upper half): full
    texture[:4, :, 3] = 80
    veil = dataclasses.replace(uv_sphere_topology(ROWS, ROWS, name="hair"), texture=texture, strands=True)
    plain = dataclasses.replace(veil, texture=texture[..., :3].copy(), strands=False)
    lashes = np.zeros((8, 16, 4), np.uint8)
    lashes[..., 2:] = (250, 80)  # blue strands behind the veil, in front of the head
    inner = dataclasses.replace(uv_sphere_topology(ROWS, ROWS, name="lashes"), texture=lashes, strands=True)
    head = uv_sphere_topology(ROWS, ROWS, color=(0.9, 0.1, 0.1))
    mesh = sphere_mesh(ROWS, ROWS)
    front, middle = mesh.vertices[0].copy(), mesh.vertices[0].copy()
    front[:, :3] *= 1.2
    middle[:, :3] *= 1.1
    layers = type(mesh)(vertices=(front, middle, mesh.vertices[0]))
    blended = render((veil, inner, head), layers, background=(0, 0, 0))
    opaque = render((plain, inner, head), layers, background=(0, 0, 0))
    assert np.abs(blended[8, 32] - opaque[8, 32]).max() <= 2  # full coverage (the cap): as the plain veil
    assert blended[44, 32, 1] < opaque[44, 32, 1] - 30  # thin: what lies behind shows through


def test_a_shell_is_drawn_before_the_parts_it_covers():
    """PartTopology.shell (hair over the scalp) goes first, whatever the parts' order: where
    the two lie at the same depth, the depth test (less) keeps the one drawn first."""
    mesh = sphere_mesh(ROWS, ROWS)
    both = type(mesh)(vertices=(mesh.vertices[0], mesh.vertices[0].copy()))
    red = uv_sphere_topology(ROWS, ROWS, color=(0.9, 0.1, 0.1))
    blue = uv_sphere_topology(ROWS, ROWS, name="hair", color=(0.1, 0.1, 0.9))
    plain = render((red, blue), both, background=(0, 0, 0))[32, 32]
    shell = render((red, dataclasses.replace(blue, shell=True)), both, background=(0, 0, 0))[32, 32]
    assert plain[0] > plain[2] + 40  # in order: the first part drawn wins the tie
    assert shell[2] > shell[0] + 40  # the shell went first


def test_only_triangles_near_a_cut_go_to_the_discarding_shader():
    alpha = np.full((16, 16), 255, np.uint8)
    alpha[:, :4] = 0  # u < 1/4 cut away
    alpha[:, 4] = 100  # below 1/2: trimmed too
    alpha[:, 12] = 200  # kept, but short of full coverage
    uv = np.array([[0.05, 0.1], [0.2, 0.1], [0.1, 0.3], [0.6, 0.1], [0.7, 0.1], [0.65, 0.4], [0.34, 0.5]])
    triangles = np.array([[0, 1, 2], [3, 4, 5], [3, 5, 6]])
    assert near_alpha(alpha, uv, triangles, 128).tolist() == [True, False, True]
    inner = np.array([[0.4, 0.1], [0.6, 0.1], [0.5, 0.3]])  # columns 6-9, grown 5-10: full
    far = np.array([[0.8, 0.1], [0.9, 0.1], [0.85, 0.3]])  # grown, it reaches column 12
    both = np.concatenate([inner, far])
    assert near_alpha(alpha, both, np.array([[0, 1, 2], [3, 4, 5]]), 255).tolist() == [False, True]


def test_a_trimmed_part_draws_the_same_split_in_two():
    """The kept triangles (plain shader) and those at the cut (discarding one) together draw
    the picture that every triangle through the discarding shader does."""
    texture = np.full((8, 16, 4), 200, np.uint8)
    texture[:4, :, 3] = 0
    part = dataclasses.replace(uv_sphere_topology(ROWS, ROWS), texture=texture)
    offscreen = Offscreen((part,), ViewConfig(size=SIZE, camera=CameraConfig(distance=0.5)))
    try:
        (drawn,) = offscreen.scene.parts
        assert drawn.vao is not None and drawn.edge_vao is not None
        split = offscreen.image(sphere_mesh(ROWS, ROWS)).astype(int)
        with offscreen.ctx:
            everything = drawn._vao(offscreen.ctx, drawn.trim_program, part.indices)
        drawn.vao, drawn.edge_vao = None, everything
        whole = offscreen.image(sphere_mesh(ROWS, ROWS)).astype(int)
    finally:
        offscreen.release()
    assert np.abs(split - whole).max() <= 2


def test_background_image_fills_the_frame(tmp_path):
    picture = np.zeros((20, 40, 3), np.uint8)
    picture[:, :20] = (0, 200, 0)
    picture[:, 20:] = (200, 200, 0)
    Image.fromarray(picture).save(tmp_path / "bg.png")
    image = render(background_image=tmp_path / "bg.png")
    assert abs(image[2, 2] - (0, 200, 0)).max() <= 3  # left half green, right yellow: not mirrored
    assert abs(image[61, 61] - (200, 200, 0)).max() <= 3
    assert abs(image[32, 32] - (0, 200, 0)).max() > 40  # the head in front


def test_missing_background_image_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match=r"renderer\.background_image: file .*nope\.png' does not exist"):
        render(background_image=tmp_path / "nope.png")


def test_lights_light_the_head():
    normal = render(background=(0, 0, 0))
    dark = LightsConfig(
        key=LightConfig(direction=(0, 0, 1), intensity=0.0),
        fill=LightConfig(direction=(0, 0, 1), intensity=0.0),
        rim=LightConfig(direction=(0, 0, -1), intensity=0.0),
        ambient=0.05,
    )
    unlit = render(background=(0, 0, 0), lights=dark)
    assert normal[32, 32].sum() > 3 * unlit[32, 32].sum()


def test_camera_yaw_and_distance():
    mesh = sphere_mesh(ROWS, ROWS)
    mesh.model = np.eye(4, dtype=np.float32)
    mesh.model[0, 3] = 0.08  # head moved to its left (+x)
    front = render(mesh=mesh, background=(0, 0, 0), samples=0)
    far = render(mesh=mesh, background=(0, 0, 0), samples=0, camera=CameraConfig(distance=1.5))
    lit = front.sum(axis=2) > 30
    assert np.nonzero(lit.any(axis=0))[0].mean() > 36  # +x is image right when facing the face
    assert (far.sum(axis=2) > 30).sum() < lit.sum() / 4
    side = render(mesh=mesh, background=(0, 0, 0), samples=0, camera=CameraConfig(distance=0.5, yaw=90))
    # seen from +x, the head at +x sits in the middle of the view and looks bigger (nearer)
    assert abs(np.nonzero((side.sum(axis=2) > 30).any(axis=0))[0].mean() - 32) < 3


def test_multisampling_blends_the_silhouette():
    sharp = render(background=(0, 0, 0), samples=0, antialias="none")
    smooth = render(background=(0, 0, 0), samples=4)
    row_sharp, row_smooth = sharp[32].sum(axis=1), smooth[32].sum(axis=1)
    edge = int(np.argmax(row_sharp > 0))  # first lit pixel from the left
    assert row_smooth[edge] < 0.9 * row_sharp[edge] or row_smooth[edge - 1] > 0  # partly covered
    assert np.abs(sharp - smooth).max() > 20 and np.abs(sharp - smooth).mean() < 3  # only at edges


def test_fxaa_blends_the_silhouette_and_nothing_else():
    sharp = render(background=(0, 0, 0), samples=0, antialias="none")
    smooth = render(background=(0, 0, 0), samples=0, antialias="fxaa")
    lit = sharp.sum(axis=2) > 0
    edge = lit ^ np.roll(lit, 1, axis=1) | lit ^ np.roll(lit, 1, axis=0)
    near_edge = edge | np.roll(edge, -1, axis=1) | np.roll(edge, -1, axis=0)
    changed = np.abs(sharp - smooth).max(axis=2) > 8
    assert changed[near_edge].mean() > 0.2  # the stair steps of the silhouette are blended
    assert not changed[~near_edge].any()  # smooth shading inside and the background are kept


def test_video_frames_skip_fxaa_on_a_software_rasterizer_unless_asked():
    parts = (uv_sphere_topology(ROWS, ROWS),)
    for moving, antialias, expected in ((True, None, False), (False, None, True), (True, "fxaa", True)):
        offscreen = Offscreen(parts, ViewConfig(size=SIZE, antialias=antialias), moving=moving)
        try:
            software = is_software(offscreen.ctx)
            assert (offscreen.fxaa is not None) == (expected or not software)
        finally:
            offscreen.release()


def test_an_eye_gets_a_cornea_highlight():
    ball = dataclasses.replace(uv_sphere_topology(ROWS, ROWS), name="ball", color=(0.35, 0.35, 0.6))
    eye = dataclasses.replace(ball, name="eye_left")
    view = {"camera": CameraConfig(distance=0.5), "background": (0, 0, 0), "antialias": "none"}
    images = []
    for part in (ball, eye):
        offscreen = Offscreen((part,), ViewConfig(size=(160, 160), **view))
        try:
            images.append(offscreen.image(sphere_mesh(ROWS, ROWS)).astype(int))
        finally:
            offscreen.release()
    plain, wet = images
    glint = wet.min(axis=2) > plain.min(axis=2) + 60  # a near-white spot where the ball has none
    assert 1 <= glint.sum() < 0.01 * glint.size
    rows, cols = np.nonzero(glint)
    assert cols.mean() > 80 and rows.mean() < 80  # toward the key light, up and to the right


def test_eyes_and_teeth_are_shaded_per_fragment_and_light_like_the_rest() -> None:
    """The eyeballs get the cornea's shader and the teeth theirs (lit per fragment: their
    decimated mesh speckled lit per vertex); a trimmed part keeps the discarding one. A tooth
    sphere lit per fragment is about as bright as the same sphere lit per vertex."""
    sphere = uv_sphere_topology(24, 24)
    assert dataclasses.replace(sphere, name="eye_left").shading == "eye"
    assert dataclasses.replace(sphere, name="teeth").shading == "tooth"
    assert sphere.shading == "surface"
    trimmed = dataclasses.replace(sphere, name="teeth", texture=np.zeros((4, 4, 4), np.uint8))
    assert trimmed.shading == "trimmed"
    config = ViewConfig(size=(96, 96), camera=CameraConfig(distance=0.6))
    images = {}
    for name in ("head", "teeth"):
        offscreen = Offscreen((dataclasses.replace(sphere, name=name),), config)
        try:
            images[name] = offscreen.image(sphere_mesh(24, 24)).astype(float)
        finally:
            offscreen.release()
    lit = images["head"].max(-1) > 60
    assert lit.mean() > 0.2
    ratio = images["teeth"][lit].mean() / images["head"][lit].mean()
    assert 0.8 < ratio < 1.25, ratio


def test_teeth_deep_in_the_mouth_are_in_shadow() -> None:
    """The teeth's own occlusion shades all their light (the molars', 0.75, to an eighth of
    it in linear light), warmed by the mouth's red and no longer following their normals:
    lit as the skin is, with a floor of the key light, the side teeth stood out as bright
    grey wedges in the mouth's corners, and their cusps, lit by their own normals, as
    crumpled paper."""
    sphere = uv_sphere_topology(24, 24, name="teeth")
    config = ViewConfig(size=(96, 96), camera=CameraConfig(distance=0.6), background=(0, 0, 0))
    images = {}
    for occlusion in (0.0, 0.75):
        own = np.full(sphere.vertex_count, occlusion, np.float32)
        offscreen = Offscreen((dataclasses.replace(sphere, occlusion=own),), config)
        try:
            images[occlusion] = offscreen.image(sphere_mesh(24, 24)).astype(float)
        finally:
            offscreen.release()
    open_, deep = images[0.0], images[0.75]
    lit = open_.max(-1) > 60
    assert lit.mean() > 0.2
    ratio = deep[lit].mean() / open_[lit].mean()
    assert 0.22 < ratio < 0.4, ratio  # sqrt(0.12) = 0.35 on the screen, less in green and blue
    warmth = {k: im[lit][:, 0].mean() / im[lit][:, 2].mean() for k, im in images.items()}
    assert warmth[0.75] > 1.1 * warmth[0.0], warmth  # the mouth's bounce: warmer than the open tooth
    # across the ball the open tooth follows its normal (lit side to shadow side), the deep
    # one hardly at all
    brightness = {k: im[lit].mean(-1) for k, im in images.items()}
    spread = {k: np.percentile(b, 95) / np.percentile(b, 5) for k, b in brightness.items()}
    assert spread[0.75] - 1 < 0.3 * (spread[0.0] - 1), spread  # measured 0.06 against 0.73


def test_cards_take_no_rim_light() -> None:
    """PartTopology.cards (the lash cards): their normals are the cards', so they get no rim
    light; a dark sphere's edge, where the rim lifts a surface, stays dark as cards."""
    sphere = uv_sphere_topology(ROWS, ROWS, color=(0.05, 0.05, 0.05))
    plain = render((sphere,), background=(0, 0, 0), antialias="none").sum(-1)
    cards = render((dataclasses.replace(sphere, cards=True),), background=(0, 0, 0), antialias="none").sum(-1)
    ys, xs = np.mgrid[: SIZE[1], : SIZE[0]]
    drawn = plain > 0
    centre = np.array([ys[drawn].mean(), xs[drawn].mean()])
    radius = np.hypot(ys - centre[0], xs - centre[1])
    edge = drawn & (radius > np.percentile(radius[drawn], 85))  # the outer ring, seen edge-on
    middle = drawn & (radius < np.percentile(radius[drawn], 30))
    assert plain[edge].mean() > cards[edge].mean() + 20, (plain[edge].mean(), cards[edge].mean())
    assert abs(plain[middle].mean() - cards[middle].mean()) < 3  # facing the camera: no rim to take off
