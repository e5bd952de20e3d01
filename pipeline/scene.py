"""What the animator hands the renderer: fixed topology once, vertex data per frame.

The topology of every part (triangles, texture coordinates, texture) is fixed for
a whole run, so a renderer uploads it once and then only the per-frame vertex
buffers, which the animator writes in the layout the GPU takes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

VERTEX_FLOATS = 6
"""Per-frame vertex layout: position xyz, unit normal xyz, float32, interleaved."""


def near_alpha(alpha: np.ndarray, uv: np.ndarray, indices: np.ndarray, below: int) -> np.ndarray:
    """(T,) bool: the triangles whose texel box (grown by one texel, for bilinear reads)
    holds a texel of `alpha` (uint8, rows from v = 1 down) under `below`: those at a trimming
    cut (128) or, for strands, short of full coverage (255). A summed-area table counts the
    texels of every box at once."""
    h, w = alpha.shape
    table = np.zeros((h + 1, w + 1), np.int64)
    table[1:, 1:] = np.cumsum(np.cumsum(alpha < below, axis=0), axis=1)
    tri = uv[indices]  # (T, 3, 2)
    c0 = np.clip(np.floor(tri[..., 0].min(1) * w).astype(int) - 1, 0, w)
    c1 = np.clip(np.ceil(tri[..., 0].max(1) * w).astype(int) + 1, 0, w)
    r0 = np.clip(np.floor((1.0 - tri[..., 1].max(1)) * h).astype(int) - 1, 0, h)
    r1 = np.clip(np.ceil((1.0 - tri[..., 1].min(1)) * h).astype(int) + 1, 0, h)
    count = table[r1, c1] - table[r0, c1] - table[r1, c0] + table[r0, c0]
    return count > 0


@dataclass(frozen=True)
class PartTopology:
    """One surface of the model (the head, an eye, ...), fixed for the run."""

    name: str
    indices: np.ndarray = field(repr=False)
    """uint32 (T, 3) triangles into the part's vertices."""
    uv: np.ndarray = field(repr=False)
    """float32 (N, 2) texture coordinates, one per vertex."""
    texture: np.ndarray | None = field(default=None, repr=False)
    """uint8 (H, W, 3) image, or None for the part's flat `color`."""
    color: tuple[float, float, float] = (0.8, 0.8, 0.8)
    specular: float = 0.2
    shininess: float = 24.0
    occludes: bool = True
    """Whether it shades the other parts in a baked ambient occlusion. The lash cards do not:
    their strands are finer than the bake's depth maps (a millimetre a texel), so their
    shadow would only flicker over the lids and eyes with the vertex density."""
    occlusion: np.ndarray | None = field(default=None, repr=False)
    """float32 (N,) its own ambient occlusion per vertex (0 open .. 1 enclosed), which a
    renderer uses instead of one it bakes: the teeth's is their depth behind the lips, since
    a bake sees them inside a mouth shut (every tooth enclosed alike)."""
    strands: bool = False
    """Whether its RGBA texture's alpha is the coverage of strands thinner than a pixel (the
    lashes, the thinning hair at a hairline) rather than a trimming mask: a renderer may blend
    the triangles short of full coverage by that alpha and draw the others opaque
    (`near_alpha(..., 255)` tells them apart)."""
    cards: bool = False
    """Whether its triangles are cards carrying strands (the lashes): their normals are the
    cards', not the strands', so a renderer lights them without the rim light and the
    Fresnel rise, which a card seen edge-on caught as a grey sheen over dark lashes."""
    shell: bool = False
    """Whether it lies over other parts, as hair over the scalp: a renderer draws it before
    the other opaque parts, so that the pixels it hides fail the depth test before they are
    shaded (a software rasterizer pays for every fragment it shades)."""
    two_sided: bool = False
    """Whether its inside shows (a long style's curtain of hair, seen past the cheeks from the
    front): a renderer that culls back faces draws them too, after the opaque parts, lit from
    the inside and shaded by the surface round it (the shaders' u_inside)."""
    still: bool = False
    """Whether it stands still in the world in every frame (a bust, while the head sways on
    it): a renderer may draw it once per view and keep its pixels (GLScene's still layer).
    Its vertices still come every frame, under the inverse of the frame's model matrix."""

    @property
    def vertex_count(self) -> int:
        return len(self.uv)

    @property
    def shading(self) -> str:
        """Which fragment shader draws it, one rule for every renderer (GL and the page):
        "trimmed" where it has an RGBA texture (its alpha trims it, or for strands is their
        coverage), "eye" for an eyeball (named eye*: the cornea's highlight per fragment),
        "tooth" for the teeth (lit per fragment: their decimated mesh speckled lit per
        vertex), else "surface"."""
        if self.texture is not None and np.shape(self.texture)[-1] == 4:
            return "trimmed"
        if self.name.startswith("eye"):
            return "eye"
        return "tooth" if self.name == "teeth" else "surface"


@dataclass
class Mesh:
    """One posed frame: vertex data for each part, in the order of `Scene.parts`."""

    vertices: tuple[np.ndarray, ...]
    """Each float32 (N, VERTEX_FLOATS), position and normal interleaved."""
    model: np.ndarray = field(default_factory=lambda: np.eye(4, dtype=np.float32))
    """Head transform (sway, nod) applied to every part."""
    time: float = 0.0


@dataclass(frozen=True)
class AudioTrack:
    """The whole utterance's audio, for renderers that mux it into a file."""

    samples: np.ndarray = field(repr=False)
    sample_rate: int

    @property
    def duration(self) -> float:
        return len(self.samples) / self.sample_rate


@dataclass(frozen=True)
class Scene:
    parts: tuple[PartTopology, ...]
    duration: float | None = None
    """Length of the run in seconds; None for an open-ended live session."""
    audio: AudioTrack | None = None
    """Known in the offline driver only."""
