"""What a face model is dressed in: its hair style and colour, its skin tone, and a bust or none.

A model offers hair styles as parts of kind "static" with params {"hair": style} (the fitted
head's come from tools/hair.py); the animator keeps the one asked for and drops the others.
A hair part's texture holds grey strands, multiplied here by the hair colour; the skin's
textures (parts with params {"skin_tone": true}) are scaled channel by channel from the
model's own tone (info "skin_rgb") to the one asked for, so the lips, flush and shading
painted into them keep their proportions; brows (a part's arrays "brows") are painted over
the skin in the hair's colour. A face drawn by seed gets a tone and a hair colour
drawn with it, unless they are named.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from mimika.pipeline.api import ConfigError, did_you_mean

from .model import HeadModel, Part

SKIN_TONES: dict[str, tuple[float, float, float]] = {
    "porcelain": (0.92, 0.76, 0.67),
    "fair": (0.86, 0.66, 0.56),
    "medium": (0.78, 0.57, 0.45),
    "olive": (0.71, 0.53, 0.38),
    "tan": (0.62, 0.43, 0.30),
    "brown": (0.47, 0.31, 0.21),
    "deep": (0.32, 0.20, 0.14),
}
"""Skin albedos (sRGB, 0..1) from light to deep; `animator.skin` takes a name or [r, g, b]."""
HAIR_COLOURS: dict[str, tuple[float, float, float]] = {
    "black": (0.05, 0.045, 0.04),
    "dark brown": (0.14, 0.09, 0.06),
    "brown": (0.26, 0.17, 0.10),
    "auburn": (0.40, 0.17, 0.08),
    "blond": (0.72, 0.58, 0.38),
    "grey": (0.58, 0.57, 0.55),
}
"""Hair albedos (sRGB, 0..1); `animator.hair_color` takes a name or [r, g, b]."""
PLAUSIBLE_HAIR: dict[str, tuple[str, ...]] = {
    "porcelain": ("blond", "auburn", "brown", "dark brown"),
    "fair": ("blond", "brown", "dark brown", "auburn"),
    "medium": ("brown", "dark brown", "black"),
    "olive": ("dark brown", "black"),
    "tan": ("dark brown", "black"),
    "brown": ("black", "dark brown"),
    "deep": ("black",),
}
"""Hair colours a face of each tone is drawn with, by seed."""

BROW_FALLBACK = (0.23, 0.15, 0.10)
"""The brows' colour on a model that has brows but no hair styles."""
BROW_OPACITY = 0.9
BROW_SHADE = 0.85
"""Brows are a little darker than the hair on the head."""

Colour = str | tuple[float, float, float]

IDENTITY_SEEDS = range(1, 7)
"""The drawn identities a picker offers (docs/ict-identities.png shows them, with their
drawn tones and hair colours): "seed 1" ... "seed 6", beside the model's own face."""
OWN_FACE = "model"
PROFILE_FACE = "profile"
"""A profile's own identity coefficients (a list), which no seed names."""


def hair_styles(model: HeadModel) -> list[str]:
    return [str(p.params["hair"]) for p in model.parts if "hair" in p.params]


def chosen_style(model: HeadModel, hair: str | None) -> str:
    """The hair style `animator.hair` asks for: named, or the model's default, or none."""
    styles = hair_styles(model)
    return hair or str(model.info.get("hair", styles[0] if styles else "none"))


def look_options(model: HeadModel, identity: str) -> dict[str, list[str]]:
    """The choices a picker offers for `model` (undressed), `identity` being the current one."""
    options: dict[str, list[str]] = {}
    if int(model.info.get("identities", 0)):
        seeds = [f"seed {n}" for n in IDENTITY_SEEDS]
        options["identity"] = [OWN_FACE, *([identity] if identity not in (OWN_FACE, *seeds) else []), *seeds]
    if styles := hair_styles(model):
        options["hair"] = [*styles, "none"]
    return options


def chosen_seed(value: str) -> int | None:
    """The seed an identity picker's value names; None for the model's own face."""
    return None if value == OWN_FACE else int(value.removeprefix("seed "))


def dress(
    model: HeadModel,
    hair: str | None,
    hair_color: Colour | None,
    skin: Colour | None,
    seed: int | None = None,
    bust: bool = True,
) -> HeadModel:
    """The model with one hair style (None: the model's default, "none": bald), the hair in
    its colour and the skin in its tone. `seed`: a drawn identity's, which picks the tone and
    the hair colour that are not named. `bust`: False drops the body's parts (params
    {"body": true})."""
    styles = hair_styles(model)
    style = chosen_style(model, hair)
    if style != "none" and style not in styles:
        offered = ", ".join([*styles, "none"])
        raise ConfigError(
            f"animator.hair: no style '{style}' in model '{model.name}' (offered: {offered}){did_you_mean(style, styles)}"
        )
    rng = np.random.default_rng(seed) if seed is not None else None
    tone_name = skin if isinstance(skin, str) else None
    if skin is None and rng is not None:
        tone_name = str(rng.choice(list(SKIN_TONES)))
    tone = _rgb("animator.skin", tone_name or skin, SKIN_TONES) if (tone_name or skin) else None
    if hair_color is None and rng is not None:
        hair_color = str(rng.choice(PLAUSIBLE_HAIR[tone_name or "fair"]))
    strands = _rgb("animator.hair_color", hair_color, HAIR_COLOURS) if hair_color is not None else None
    own_tone = model.info.get("skin_rgb")
    own_hair = next((p.color for p in model.parts if "hair" in p.params), BROW_FALLBACK)
    parts = []
    for part in model.parts:
        if part.params.get("body") and not bust:
            continue
        if "hair" in part.params:
            if part.params["hair"] == style:
                parts.append(_coloured_hair(part, strands or part.color))
            continue
        if tone is not None and own_tone and part.params.get("skin_tone") and part.texture is not None:
            part = _toned(part, np.asarray(tone) / np.asarray(own_tone))
        if "brows" in part.arrays and part.texture is not None:
            part = _browed(part, strands or own_hair)
        parts.append(part)
    return replace(model, parts=parts)


def _rgb(
    key: str, value: Colour | None, names: dict[str, tuple[float, float, float]]
) -> tuple[float, float, float]:
    if isinstance(value, str):
        if value not in names:
            raise ConfigError(
                f"{key}: unknown colour '{value}' (known: {', '.join(names)}){did_you_mean(value, list(names))}"
            )
        return names[value]
    assert value is not None
    return value


def _coloured_hair(part: Part, colour: tuple[float, float, float]) -> Part:
    """The grey strands times the colour (kept in part.color for the renderer's untextured use)."""
    texture = part.texture
    if texture is None:
        return replace(part, color=colour)
    rgb = texture[..., :3].astype(np.float32) * np.asarray(colour, np.float32)
    return replace(part, texture=_with_rgb(texture, rgb), color=colour)


def _browed(part: Part, colour: tuple[float, float, float]) -> Part:
    """The brows (params arrays "brows": coverage in the texture's layout) painted in a shade
    of the hair colour over the skin."""
    assert part.texture is not None
    cover = part.arrays["brows"].astype(np.float32)[..., None] / 255 * BROW_OPACITY
    brow = np.asarray(colour, np.float32) * 255 * BROW_SHADE
    rgb = part.texture[..., :3] * (1 - cover) + brow * cover
    return replace(part, texture=_with_rgb(part.texture, rgb))


def _toned(part: Part, gain: np.ndarray) -> Part:
    assert part.texture is not None
    return replace(part, texture=_with_rgb(part.texture, part.texture[..., :3] * gain.astype(np.float32)))


def _with_rgb(texture: np.ndarray, rgb: np.ndarray) -> np.ndarray:
    """The texture with new colours (0..255, rounded and clipped) and its own alpha, if any."""
    return np.dstack([np.clip(np.round(rgb), 0, 255).astype(np.uint8), texture[..., 3:]])
