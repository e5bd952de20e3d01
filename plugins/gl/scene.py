"""The one scene every renderer draws: parts uploaded once, vertices written per frame.

`GLScene` owns programs, buffers and textures on a moderngl context and draws a
Mesh into whatever framebuffer is bound (an offscreen MSAA one or a window's).

Conventions: `Mesh.model` is a maths-convention matrix (column vectors, translation in
model[:3, 3]); texture images are rows top first and uv (0, 0) is the image's bottom-left
corner (v = 1 is row 0), as in OpenGL and OBJ.
"""

from __future__ import annotations

from pathlib import Path

import moderngl
import numpy as np
from PIL import Image

from mimika.pipeline.api import VERTEX_FLOATS, ConfigError, Mesh, PartTopology, StageError, near_alpha

from . import occlusion, shaders
from .camera import CameraConfig, LightsConfig, ViewConfig, gl_bytes, projection_matrix, view_matrix
from .still import StillLayer, can_hold

_BACKGROUND_QUAD = np.array([-1, -1, 1, -1, -1, 1, 1, 1], dtype=np.float32)


def light_uniforms(lights: LightsConfig) -> dict[str, float | tuple[float, ...]]:
    """The shaders' light uniforms for `lights` (directions normalised, colours times
    intensity): what GLScene sets, for other renderers of the same GLSL (the web page)."""
    values: dict[str, float | tuple[float, ...]] = {}
    for name in ("key", "fill", "rim"):
        light = getattr(lights, name)
        direction = np.asarray(light.direction, dtype=np.float64)
        norm = float(np.linalg.norm(direction))
        if norm < 1e-9:
            raise ConfigError(f"renderer.lights.{name}.direction: must not be zero")
        values[f"u_{name}_dir"] = tuple(float(c) for c in direction / norm)
        values[f"u_{name}_color"] = tuple(float(c * light.intensity) for c in light.color)
    values["u_ambient"] = float(lights.ambient)
    return values


FRAGMENT_SHADERS = {"eye": shaders.EYE_FRAGMENT, "tooth": shaders.TOOTH_FRAGMENT}
"""The per-fragment shaders beside the plain one, by PartTopology.shading's name (a trimmed
part's triangles take the plain program, and those at its cuts the discarding one)."""


def _uniform(program: moderngl.Program, name: str) -> moderngl.Uniform:
    """`program[name]` as the uniform the shaders declare (moderngl types a member as any
    of uniform, block, attribute or varying)."""
    member = program[name]
    if not isinstance(member, moderngl.Uniform):
        raise StageError(f"the shader's '{name}' is not a uniform")
    return member


class _Part:
    """GPU side of one PartTopology: static uv and index buffers, one dynamic vertex buffer.

    A part with a trimming mask (RGBA texture) is split in two draws: the triangles whose
    texels are all kept go with the plain program (early depth test), only those near a
    cut with the discarding one (`trim_program`). A strands part's alpha is coverage: its
    fully covered triangles go with the plain program, the others with the blending one
    (`strands_program`), drawn after everything else."""

    def __init__(
        self,
        ctx: moderngl.Context,
        program: moderngl.Program,
        part: PartTopology,
        trim_program: moderngl.Program | None = None,
        strands_program: moderngl.Program | None = None,
    ) -> None:
        self.topology = part
        self.program = program
        self.trim_program = trim_program
        n = part.vertex_count
        self.vertices = ctx.buffer(reserve=n * VERTEX_FLOATS * 4, dynamic=True)
        self.uv = ctx.buffer(np.ascontiguousarray(part.uv, dtype=np.float32).tobytes())
        self.occlusion = ctx.buffer(reserve=max(n, 1) * 4)  # baked at the first draw; 0 until then
        self.occlusion.clear()
        indices = np.ascontiguousarray(part.indices, dtype=np.uint32).reshape(-1, 3)
        self.buffers: list[moderngl.Buffer] = []
        strands = part.strands and strands_program is not None and trim_program is not None
        edge = np.zeros(len(indices), bool)
        if texture_channels(part) == 4 and trim_program is not None:
            # strands: the triangles short of full coverage are blended, the others opaque
            edge = near_alpha(
                np.asarray(part.texture)[..., 3], np.asarray(part.uv), indices, 255 if strands else 128
            )
        self.whole_indices, self.edge_indices = indices[~edge], indices[edge]
        self.vao = self._vao(ctx, program, indices[~edge])
        self.edge_vao = None
        self.strands_vao = None
        """Strands short of full coverage are drawn blended after everything else (STRANDS_FRAGMENT)."""
        if strands:
            assert strands_program is not None  # in `strands`
            self.strands_vao = self._vao(ctx, strands_program, indices[edge])
        elif trim_program is not None:
            self.edge_vao = self._vao(ctx, trim_program, indices[edge])
        self._written: np.ndarray | None = None
        self.texture: moderngl.Texture | None = None
        if part.texture is not None:
            # a fourth channel is a trimming mask: the fragment shader discards where it is 0
            channels = texture_channels(part)
            image = np.ascontiguousarray(np.asarray(part.texture, dtype=np.uint8)[::-1, :, :channels])
            self.texture = ctx.texture((image.shape[1], image.shape[0]), channels, image.tobytes())
            self.texture.build_mipmaps()
            # nearest mip level, bilinear within it: trilinear costs llvmpipe ~7% of a frame
            self.texture.filter = (moderngl.LINEAR_MIPMAP_NEAREST, moderngl.LINEAR)
            self.texture.repeat_y = False

    def _vao(
        self, ctx: moderngl.Context, program: moderngl.Program, indices: np.ndarray
    ) -> moderngl.VertexArray | None:
        if not len(indices):
            return None
        buffer = ctx.buffer(np.ascontiguousarray(indices, dtype=np.uint32).tobytes())
        self.buffers.append(buffer)
        return ctx.vertex_array(
            program,
            [
                (self.vertices, "3f 3f", "in_position", "in_normal"),
                (self.uv, "2f", "in_uv"),
                (self.occlusion, "1f", "in_occlusion"),
            ],
            index_buffer=buffer,
            index_element_size=4,
        )

    def write(self, vertices: np.ndarray) -> None:
        """Upload this frame's vertices. A read-only array that is the very one uploaded last
        time is not sent again: an animator hands back its frozen array for a part that did
        not move (a writable one may have been refilled in place, so it always goes)."""
        if vertices is self._written and not vertices.flags.writeable:
            return
        if vertices.dtype != np.float32 or vertices.shape != (self.topology.vertex_count, VERTEX_FLOATS):
            raise StageError(
                f"part '{self.topology.name}': vertex data is {vertices.dtype} {vertices.shape}, "
                f"expected float32 ({self.topology.vertex_count}, {VERTEX_FLOATS})"
            )
        self.vertices.write(vertices if vertices.flags.c_contiguous else np.ascontiguousarray(vertices))
        self._written = vertices

    def release(self) -> None:
        for obj in (
            self.vao,
            self.edge_vao,
            self.strands_vao,
            self.vertices,
            self.uv,
            self.occlusion,
            *self.buffers,
            self.texture,
        ):
            if obj is not None:
                obj.release()


def texture_channels(part: PartTopology) -> int:
    """4 for an RGBA texture (its alpha a trimming mask, or a strands part's coverage), else 3
    (or 0 without a texture)."""
    if part.texture is None:
        return 0
    return 4 if np.shape(part.texture)[-1] == 4 else 3


def load_background(path: Path, size: tuple[int, int]) -> np.ndarray:
    """The image scaled and centre-cropped to cover `size`, as uint8 RGB rows top first."""
    try:
        with Image.open(path) as image:
            image = image.convert("RGB")
            w, h = size
            scale = max(w / image.width, h / image.height)
            scaled = image.resize((max(w, round(image.width * scale)), max(h, round(image.height * scale))))
            left, top = (scaled.width - w) // 2, (scaled.height - h) // 2
            return np.asarray(scaled.crop((left, top, left + w, top + h)))
    except FileNotFoundError:
        raise ConfigError(f"renderer.background_image: file '{path}' does not exist") from None
    except OSError as exc:
        raise ConfigError(f"renderer.background_image: cannot read '{path}' as an image ({exc})") from None


class GLScene:
    """Draws the parts with the configured camera, lights and background.

    `flip_y` draws upside down, so that a framebuffer read returns image rows top
    first with no copy (offscreen renderers); a window leaves it False.
    """

    def __init__(
        self,
        ctx: moderngl.Context,
        parts: tuple[PartTopology, ...],
        config: ViewConfig,
        size: tuple[int, int],
        flip_y: bool = False,
    ) -> None:
        self.ctx = ctx
        self.config = config
        self.flip_y = flip_y
        self.program = ctx.program(
            vertex_shader=shaders.SURFACE_VERTEX, fragment_shader=shaders.SURFACE_FRAGMENT
        )
        # parts with a trimming mask get their own program: a shader that can discard costs
        # llvmpipe its early depth test, so the others keep the one without
        trimmed = any(texture_channels(p) == 4 for p in parts)
        self.trim_program = (
            ctx.program(vertex_shader=shaders.SURFACE_VERTEX, fragment_shader=shaders.TRIMMED_FRAGMENT)
            if trimmed
            else None
        )
        special = {
            name: ctx.program(vertex_shader=shaders.SURFACE_VERTEX, fragment_shader=source)
            for name, source in FRAGMENT_SHADERS.items()
            if any(p.shading == name for p in parts)
        }
        self.strands_program = (
            ctx.program(vertex_shader=shaders.SURFACE_VERTEX, fragment_shader=shaders.STRANDS_FRAGMENT)
            if trimmed and any(p.strands for p in parts)
            else None
        )
        self.programs = [
            p
            for p in (self.program, self.trim_program, self.strands_program, *special.values())
            if p is not None
        ]
        self.parts = [
            _Part(
                ctx,
                special.get(part.shading, self.program),
                part,
                self.trim_program if texture_channels(part) == 4 else None,
                self.strands_program,
            )
            for part in parts
        ]
        self.drawn = [np.unique(np.asarray(p.indices, dtype=np.int64)) for p in parts]
        """Per part, the vertex rows its triangles use (a trimmed surface's others are cut away)."""
        self.occlusion_baked = not config.occlusion
        """False until the first frame drawn has baked the per-vertex occlusion."""
        self.still = [part.topology.still for part in self.parts]
        self._still_layer: StillLayer | None = None
        self._view = 0
        """Counts changes of camera, lights and background: each makes the still layer stale."""
        self.size = size
        self.camera = config.camera
        self.set_lights(config.lights)
        self._background: (
            tuple[moderngl.Program, moderngl.Buffer, moderngl.VertexArray, moderngl.Texture] | None
        )
        self._background = None
        if config.background_image is not None:
            self._set_background_image(load_background(config.background_image, size))
        self.set_camera(config.camera)

    @property
    def has_background_image(self) -> bool:
        """A picture behind the head (it has edges of its own for FXAA to smooth)."""
        return self._background is not None

    def set_camera(self, camera: CameraConfig, size: tuple[int, int] | None = None) -> None:
        """New view or new frame size (a resized window)."""
        self._view += 1
        self.camera = camera
        if size is not None:
            self.size = size
        w, h = self.size
        view, proj = view_matrix(camera), projection_matrix(camera, w / h, self.flip_y)
        self.clip = proj @ view
        """Projection @ view: where a model-space point lands (before Mesh.model)."""
        for program in self.programs:
            _uniform(program, "u_view").write(gl_bytes(view))
            _uniform(program, "u_proj").write(gl_bytes(proj))

    def set_lights(self, lights: LightsConfig) -> None:
        self._view += 1
        for name, value in light_uniforms(lights).items():
            for program in self.programs:
                if name in program:  # the eye shader reads the key and fill only per fragment
                    _uniform(program, name).value = value

    def _bake_occlusion(self, mesh: Mesh) -> None:
        """Per-vertex ambient occlusion of this mesh (the first drawn), or of an equal mesh
        baked earlier in this process, into each part's occlusion buffer."""
        self.occlusion_baked = True
        key = occlusion.parts_key([p.topology for p in self.parts], mesh.vertices)
        baked = occlusion.cached(key)
        if baked is None:
            none = np.zeros((0, 3), np.uint32)
            draws = [
                (p.vertices, p.uv, p.whole_indices, p.edge_indices, p.texture if p.trim_program else None)
                if p.topology.occludes
                else (p.vertices, p.uv, none, none, None)  # shaded, shading nothing
                for p in self.parts
            ]
            baked = occlusion.bake(self.ctx, draws, mesh.vertices)
            occlusion.remember(key, baked)
        topologies = [p.topology for p in self.parts]
        for part, values in zip(self.parts, occlusion.own_or_baked(topologies, baked), strict=True):
            if len(values):
                part.occlusion.write(np.ascontiguousarray(values, dtype=np.float32))

    def _set_background_image(self, image: np.ndarray) -> None:
        program = self.ctx.program(
            vertex_shader=shaders.BACKGROUND_VERTEX, fragment_shader=shaders.BACKGROUND_FRAGMENT
        )
        _uniform(program, "u_flip").value = -1.0 if self.flip_y else 1.0
        quad = self.ctx.buffer(_BACKGROUND_QUAD.tobytes())
        vao = self.ctx.vertex_array(program, [(quad, "2f", "in_pos")])
        texture = self.ctx.texture(
            (image.shape[1], image.shape[0]), 3, np.ascontiguousarray(image[::-1]).tobytes()
        )
        texture.repeat_x = texture.repeat_y = False
        self._background = (program, quad, vao, texture)
        self._view += 1

    def draw(self, mesh: Mesh) -> None:
        """Clear the bound framebuffer and draw `mesh` into it; where parts stand still
        (PartTopology.still) and the framebuffer is one of ours, start instead from the still
        layer, drawn once per view, and draw only the parts that move."""
        if len(mesh.vertices) != len(self.parts):
            raise StageError(f"mesh has {len(mesh.vertices)} parts, the scene has {len(self.parts)}")
        ctx = self.ctx
        target = ctx.fbo
        if not self.occlusion_baked:
            for part, vertices in zip(self.parts, mesh.vertices, strict=True):
                part.write(vertices)
            self._bake_occlusion(mesh)  # into a framebuffer of its own
            target.use()
        if not any(self.still) or not can_hold(ctx, target):
            self._clear()
            self._draw_parts(mesh, [True] * len(self.parts))
            return
        layer = self._still_layer
        if layer is None or not layer.fits(target, self._view):
            if layer is not None:
                layer.release()
            layer = self._still_layer = StillLayer(ctx, target, self._view)
            layer.fbo.use()
            self._clear()
            self._draw_parts(mesh, self.still)
        layer.copy_into(target)
        self._draw_parts(mesh, [not still for still in self.still])

    def _clear(self) -> None:
        """The bound framebuffer cleared to the background colour, and the image drawn if any."""
        ctx = self.ctx
        r, g, b = self.config.background
        ctx.clear(r, g, b, 1.0, depth=1.0)
        if self._background is not None:
            ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
            self._background[3].use(0)
            self._background[2].render(moderngl.TRIANGLE_STRIP)

    def _draw_parts(self, mesh: Mesh, which: list[bool]) -> None:
        """The parts flagged in `which`, with this frame's vertices and model matrix."""
        ctx = self.ctx
        ctx.front_face = "cw" if self.flip_y else "ccw"
        ctx.enable(moderngl.DEPTH_TEST)
        if self.config.cull_back_faces:
            ctx.enable(moderngl.CULL_FACE)
        else:
            ctx.disable(moderngl.CULL_FACE)
        for program in self.programs:
            _uniform(program, "u_model").write(gl_bytes(np.asarray(mesh.model)))
        drawn = [part for part, wanted in zip(self.parts, which, strict=True) if wanted]
        drawn.sort(key=lambda part: not part.topology.shell)  # shells first, the rest in order
        for part, vertices, wanted in zip(self.parts, mesh.vertices, which, strict=True):
            if wanted:
                part.write(vertices)
        # everything opaque first (shells before what they cover), then the triangles at cuts
        # (their shader discards, so llvmpipe tests their depth late): most of them then lie
        # behind what is drawn
        for part in drawn:
            if part.vao is not None:
                self._draw(part, part.program, part.vao)
        for part in drawn:
            if part.edge_vao is not None and part.trim_program is not None:
                self._draw(part, part.trim_program, part.edge_vao)
        # insides where they show: after what hides most of them, so those pixels fail the
        # depth test before they are shaded
        insides = [part for part in drawn if part.topology.two_sided] if self.config.cull_back_faces else []
        self._draw_insides(insides, blended=False)
        strands = [part for part in drawn if part.strands_vao is not None]
        if strands and self.strands_program is not None:  # over everything, hiding nothing
            target = ctx.fbo
            ctx.enable(moderngl.BLEND)  # the colour blended, the target's alpha kept
            # colour and alpha apart (moderngl takes four; its stub declares two)
            ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA, moderngl.ZERO, moderngl.ONE  # type: ignore[assignment]
            target.depth_mask = False  # kept by the framebuffer: restored whatever happens
            try:
                for part in strands:  # a two-sided part's inside before its outside, as the page does
                    assert part.strands_vao is not None  # filtered above
                    if part in insides:
                        self._draw_insides([part], blended=True)
                    self._draw(part, self.strands_program, part.strands_vao)
            finally:
                target.depth_mask = True
                ctx.disable(moderngl.BLEND)

    def _draw_insides(self, parts: list[_Part], blended: bool) -> None:
        """The back faces of two-sided parts (PartTopology.two_sided), lit from the inside:
        their opaque and trimmed triangles, or (`blended`) their strands short of full cover."""
        if not parts:
            return
        self.ctx.cull_face = "front"
        try:
            for part in parts:
                draws = (
                    [(self.strands_program, part.strands_vao)]
                    if blended
                    else [(part.program, part.vao), (part.trim_program, part.edge_vao)]
                )
                for program, vao in draws:
                    if program is not None and vao is not None:
                        self._draw(part, program, vao, inside=True)
        finally:
            self.ctx.cull_face = "back"

    def _draw(
        self, part: _Part, program: moderngl.Program, vao: moderngl.VertexArray, inside: bool = False
    ) -> None:
        topo = part.topology
        _uniform(program, "u_inside").value = 1.0 if inside else 0.0
        if "u_cards" in program:  # the teeth's own light has no rim to take off
            _uniform(program, "u_cards").value = 1.0 if topo.cards else 0.0
        _uniform(program, "u_specular").value = topo.specular
        _uniform(program, "u_shininess").value = topo.shininess
        if part.texture is not None:
            part.texture.use(0)
            _uniform(program, "u_texture").value = 0
            _uniform(program, "u_textured").value = True
        else:
            _uniform(program, "u_textured").value = False
            _uniform(program, "u_color").value = tuple(topo.color)
        vao.render(moderngl.TRIANGLES)

    def release(self) -> None:
        for part in self.parts:
            part.release()
        self.parts = []
        if self._still_layer is not None:
            self._still_layer.release()
            self._still_layer = None
        if self._background is not None:
            for obj in self._background:
                obj.release()
            self._background = None
        for program in self.programs:
            program.release()
