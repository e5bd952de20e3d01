"""The `nurbs` animator: FaceTrack weights -> posed control nets -> tessellated vertices.

Per frame only control points move (fixed knots, fixed topology, PAPER.md section 2):
the head net is the base plus weighted target displacements (or the paper's
midpoint blending), the eyes rotate with the gaze channels, the eyelids' nets are
rebuilt at the margin angles that blink and emotion ask for, and head sway goes
into the model matrix. Each surface is then evaluated by its precomputed
tessellator straight into the renderer's float32 layout.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from functools import partial
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field

from mimika.pipeline.api import (
    EXPRESSIONS,
    VISEMES,
    Animator,
    BuildContext,
    CameraConfig,
    ConfigError,
    FaceTrack,
    Mesh,
    PartTopology,
    StageConfig,
    ViewConfig,
    check_look,
    limit_blas_threads,
    pixel_size,
)

from .blend import midpoint_blend, weighted_pose
from .decimate import Reduction, decimate
from .detail import DetailTree, detail_tree, fixed_vertices, grid_side
from .looks import OWN_FACE, PROFILE_FACE, chosen_seed, chosen_style, dress, look_options
from .model import HeadModel, Part, builtin_model_paths, load_model
from .primitives import PIVOT, lid_net, rotation
from .rig import RECIPES, ArkitRig, apply_identity, identity_coefficients, neutral_mesh
from .seams import weld_seams
from .setup import load_setup, save_setup, setup_key
from .texture import photo_texture
from .topology import part_topologies

_ACTIVE = 1e-4
_IDENTITY = np.eye(4, dtype=np.float32)
PORTRAIT_PIXEL = pixel_size(ViewConfig(camera=CameraConfig(distance=0.58)))
"""Metres a pixel spans at the face in the default profile's portrait (640 x 640, 0.58 m
away, 30 degrees): the adaptive tolerance's unit until a renderer says otherwise."""


Unit = Annotated[float, Field(ge=0.0, le=1.0)]


class IdentitySeed(StageConfig):
    seed: int


class NurbsAnimator(Animator["NurbsAnimator.Config"]):
    """Poses the paper's NURBS head from a FaceTrack."""

    class Config(StageConfig):
        model: str = "head"
        """A face model registered through `mimika_face_models`, or a path to a .npz file."""
        tessellation: int = Field(96, ge=4, le=1024)
        """Vertices per side of the head's uniform tessellation (with `detail: adaptive`, the
        finest grid is the next 2^k + 1 up)."""
        detail: Literal["adaptive", "uniform"] = "adaptive"
        """adaptive: a skin surface's triangles are merged where the surface is flat enough
        in every pose (plugins/nurbs/detail.py); uniform: the paper's grid, every cell drawn."""
        tolerance: float = Field(1.0, gt=0.0)
        """adaptive: the largest gap left between the surface and its triangles, in pixels of
        the renderer's view (or of a 640 x 640 portrait for a renderer without one)."""
        angle_tolerance: float = Field(4.0, gt=0.0)
        """adaptive: the largest angle, in degrees, between a normal and the interpolated one."""
        mesh_share: float = Field(0.4, gt=0.0, le=1.0)
        """adaptive: the share of a mesh part's triangles drawn (the fitted head's teeth and
        gums) in the default portrait, more for larger pixels' worth of face, fewer for smaller
        (plugins/nurbs/decimate.py); 1 draws them whole. At 0.3 the front teeth, lit as open
        since they have their own occlusion, differed from the whole mesh's by 1.21/255 in
        disgust (tools/picture_guard.py; 1.11 at 0.4)."""
        blend: Literal["weighted", "midpoint"] = "weighted"
        texture: str | None = None
        """A frontal photo to map onto the face instead of the built-in skin texture."""
        eye_tessellation: int = Field(24, ge=4, le=256)
        identity: list[float] | IdentitySeed | None = None
        """For models with identity shapes (model: ict): ICT identity coefficients, or
        `{seed: N}` for a random plausible face."""
        hair: str | None = None
        """A hair style the model offers (the fitted head: short, long), "none" for none; unset,
        the model's own (plugins/nurbs/looks.py)."""
        hair_color: str | tuple[Unit, Unit, Unit] | None = None
        """A name of looks.HAIR_COLOURS (black, dark brown, brown, auburn, blond, grey) or
        [r, g, b] in 0..1; unset, the model's, or one drawn with an identity's seed."""
        skin: str | tuple[Unit, Unit, Unit] | None = None
        """A skin tone of looks.SKIN_TONES (porcelain, fair, medium, olive, tan, brown, deep) or
        [r, g, b] in 0..1; unset, the model's, or one drawn with an identity's seed."""
        bust: bool = True
        """Draw the shoulders and garment where the model has them (the fitted head)."""
        recipes: str | None = None
        """For ARKit-rigged models (model: ict): a YAML table of visemes and emotions as ARKit
        weights, instead of the built-in plugins/nurbs/recipes.yaml."""

    def __init__(
        self, config: NurbsAnimator.Config | None = None, context: BuildContext | None = None
    ) -> None:
        super().__init__(config, context)
        limit_blas_threads()  # its per-frame products are small: a second BLAS thread only spins
        cfg = self.config
        self.model = resolve_model(cfg.model, self.context)
        identity = self._identity_name()
        self._looks = look_options(self.model, identity)
        self._look = {"identity": identity, "hair": chosen_style(self.model, cfg.hair)}
        if cfg.identity is not None:
            spec = cfg.identity.seed if isinstance(cfg.identity, IdentitySeed) else cfg.identity
            count = int(self.model.info.get("identities", 0))
            self.model = apply_identity(self.model, identity_coefficients(spec, count, cfg.model))
        seed = cfg.identity.seed if isinstance(cfg.identity, IdentitySeed) else None
        self.model = dress(self.model, cfg.hair, cfg.hair_color, cfg.skin, seed, cfg.bust)
        self._body = [k for k, p in enumerate(self.model.parts) if p.params.get("body")]
        """Slots of the parts that do not turn with the head (the bust)."""
        head = self.model.head
        self.head = head
        self.base = head.control.astype(np.float64)
        self.shape = self.base.shape
        self.rig: ArkitRig | None = None
        if self.model.info.get("rig") == "arkit":
            recipes = self.context.resolve(cfg.recipes) if cfg.recipes else RECIPES
            self.rig = ArkitRig(self.model, recipes)
        size = self._grid_side(head)
        self._head_tess = head.surface().tessellator(size, size)
        self._sizes: dict[str, tuple[int, int]] = {head.name: (size, size)}
        self._tess = {head.name: self._head_tess}
        for part in self.model.parts:
            if part.kind == "head":
                continue
            if part.kind == "mesh":
                self._sizes[part.name] = (part.control.shape[0], 1)
                continue
            if part.kind == "skin":
                skin = self._grid_side(part)
                self._sizes[part.name] = (skin, skin)
                self._tess[part.name] = part.surface().tessellator(skin, skin)
                continue
            e = cfg.eye_tessellation
            grid = (e, e * 2 // 3 + 1) if part.kind in ("eye", "static") else (max(8, e // 2), max(6, e // 3))
            if "grid" in part.params:  # a static part that says how finely it is drawn (hair)
                grid = (int(part.params["grid"][0]), int(part.params["grid"][1]))
            self._sizes[part.name] = grid
            self._tess[part.name] = part.surface().tessellator(*grid)
        self._static = {
            p.name: _frozen(self._tess[p.name].evaluate().copy())
            for p in self.model.parts
            if p.kind == "static"
        }
        self._init_targets()
        self._evaluated: dict[str, tuple[object, np.ndarray]] = {}
        """Per moving part other than the head: (its pose, its frozen vertices)."""
        self._track: FaceTrack | None = None
        self._channel_index: dict[str, int] = {}
        self._values: np.ndarray | None = None
        self._gpu_layout: Any = None
        """plugins/nurbs/gpu.py's FrameLayout, once the web renderer asks for frames."""
        self._photo = None
        if cfg.texture:
            self._photo = photo_texture(self.context.resolve(cfg.texture), self._head_tess.evaluate()[:, :3])
        targets = (
            [self.rig.base, self.rig.deltas]
            if self.rig is not None
            else [self.viseme_deltas, self.emotion_deltas]
        )
        key = setup_key(self.model, self._sizes, targets, cfg.detail)
        kept = load_setup(key)
        self._welds, self._weld_frames = weld_seams(
            self.model, self.rig, self._sizes, self._tess, kept[0] if kept else None
        )
        self._detail: dict[str, DetailTree] = kept[1] if kept else {}
        if cfg.detail == "adaptive" and kept is None:
            welded = {slot: weld.vertex for slot, _, weld in self._welds}
            for slot, part in enumerate(self.model.parts):
                if part.kind in ("head", "skin"):
                    tess = self._tess[part.name]
                    forced = fixed_vertices(tess, part.texture, welded.get(slot))
                    self._detail[part.name] = detail_tree(self._extreme_poses(slot), forced)
        if kept is None:
            save_setup(key, [weld for _, _, weld in self._welds], self._detail)
        self._pixel_size = PORTRAIT_PIXEL
        self._topology: tuple[PartTopology, ...] | None = None
        self._reduced: dict[str, Reduction] = {}
        """Per mesh part drawn decimated, how (plugins/nurbs/decimate.py)."""
        self._drawn: dict[str, np.ndarray] = {}
        """Per adaptive part, the rows of its grid that its triangles use (what mesh_at gives)."""
        self._grids = {
            name: np.empty((self._tess[name].vertex_count, 6), np.float32) for name in self._detail
        }
        """Per adaptive part, its whole grid, evaluated and welded before the drawn rows are taken."""

    def _grid_side(self, part: Part) -> int:
        side = _skin_size(part, self.config.tessellation)
        return grid_side(side) if self.config.detail == "adaptive" else side

    def _extreme_poses(self, slot: int) -> np.ndarray:
        """(P, vertices, 6) of skin part `slot` in its neutral pose and with each target at
        full weight: where the adaptive triangulation must hold."""
        part = self.model.parts[slot]
        tess = self._tess[part.name]
        if self.rig is not None:
            rig = self.rig
            skin = [p.name for p in rig.skin].index(part.name)
            arkit = np.eye(len(rig.names) + 1, len(rig.names))  # each target, then none

            def net(k: int) -> np.ndarray:
                return rig.net(rig.skin_pose(arkit[k]), skin)  # a view of the rig's buffer

            count = len(arkit)
        else:
            deltas = np.vstack([self.viseme_deltas, self.emotion_deltas, np.zeros((1, self.base.size))])

            def net(k: int) -> np.ndarray:
                return self.base + deltas[k].reshape(self.shape)

            count = len(deltas)
        return np.stack([tess.evaluate(net(k)).copy() for k in range(count)])

    # -- set-up ------------------------------------------------------------------------

    def _init_targets(self) -> None:
        flat = self.base.size
        targets = self.model.targets

        def dense(names: list[str]) -> np.ndarray:
            d = np.zeros((len(names), flat))
            for k, name in enumerate(names):
                t = targets[name]
                rows = d[k].reshape(-1, 3)
                rows[t.index] = t.delta
            return d

        self.viseme_names = [v for v in VISEMES if v in targets]
        self.emotion_names = [e for e in EXPRESSIONS if e in targets]
        self.viseme_deltas = dense(self.viseme_names)
        self.emotion_deltas = dense(self.emotion_names)
        self.closure_names = [n for n in self.viseme_names if targets[n].dominates]
        mask = np.zeros(flat // 3)
        for name in self.closure_names:
            for region in targets[name].dominates:
                mask[self.model.regions[region]] = 1.0
        self.closure_mask = mask
        self.viseme_jaw = np.array([targets[n].jaw for n in self.viseme_names])
        self.emotion_jaw = np.array([targets[n].jaw for n in self.emotion_names])
        self.emotion_lids = np.array(
            [
                [targets[e].lids.get("upper", 0.0), targets[e].lids.get("lower", 0.0)]
                for e in self.emotion_names
            ]
        ).reshape(-1, 2)
        # breath: the neck's lowest rows swell and rise a little
        v_rows = np.linspace(0, 1, self.shape[1])
        w = np.clip((v_rows - 0.85) / 0.15, 0, 1)[None, :, None]
        radial = self.base.copy()
        radial[..., 1] = 0.0
        radial[..., 2] -= PIVOT[2]
        radial /= np.maximum(np.linalg.norm(radial, axis=-1, keepdims=True), 1e-9)
        self.breath_delta = (w * (0.0015 * radial + np.array([0.0, 0.001, 0.0]))).reshape(-1)
        self._pose = np.empty(flat)

    # -- the stage -----------------------------------------------------------------------

    def bind(self, track: FaceTrack) -> None:
        self._track = track
        self._channel_index = dict(track.index)
        self._values = np.empty(len(track.channels))

    def topology(self) -> tuple[PartTopology, ...]:
        if self._topology is None:
            cfg = self.config
            distance = cfg.tolerance * self._pixel_size
            angle = np.radians(cfg.angle_tolerance)
            indices = {name: tree.triangles(distance, angle) for name, tree in self._detail.items()}
            self._reduced = {}
            if cfg.detail == "adaptive" and self.rig is not None:  # only a rigged model has meshes
                share = min(1.0, cfg.mesh_share * (PORTRAIT_PIXEL / self._pixel_size) ** 2)
                for part in self.model.parts:
                    if part.kind == "mesh" and "uv" not in part.arrays:  # a decimation keeps no uv
                        arrays, deltas = part.arrays, self.rig.mesh_deltas[part.name]
                        reduction = decimate(
                            part.control, arrays["normals"], arrays["triangles"], deltas, share
                        )
                        if reduction is not None:
                            self._reduced[part.name] = reduction
            self._topology, self._drawn = part_topologies(
                self.model, self._sizes, self._photo, indices, self._reduced
            )
        return self._topology

    def mesh_neutral(self, name: str) -> np.ndarray:
        """(N, 6) a mesh part's neutral vertices as drawn (its decimation's, if it has one)."""
        self.topology()
        reduction = self._reduced.get(name)
        if reduction is not None:
            return reduction.neutral
        return neutral_mesh(self.model.part(name))

    def mesh_deltas(self, name: str) -> np.ndarray:
        """(targets, N * 3) a rigged mesh part's target deltas, as drawn."""
        assert self.rig is not None, "only a rigged model has mesh parts with targets"
        self.topology()
        reduction = self._reduced.get(name)
        return self.rig.mesh_deltas[name] if reduction is None else reduction.target_deltas

    def drawn_rows(self, name: str) -> np.ndarray | None:
        """For a part drawn adaptively, the rows of its grid that are its vertices."""
        self.topology()
        return self._drawn.get(name)

    # --- ScreenDetail (pipeline/capabilities.py) ---------------------------------------
    def set_pixel_size(self, metres: float) -> None:
        """The size of a pixel at the face, from the renderer's view: the tolerance's unit."""
        if metres > 0 and metres != self._pixel_size:
            self._pixel_size = metres
            self._topology = None

    # --- LookChoice (pipeline/capabilities.py): the page's identity and hair pickers ---------
    def look_options(self) -> dict[str, list[str]]:
        return {name: list(values) for name, values in self._looks.items()}

    def current_look(self) -> dict[str, str]:
        return {name: self._look[name] for name in self._looks}

    def dressed(self, look: Mapping[str, str]) -> NurbsAnimator:
        """This animator's model in `look`; its tone and hair colour drawn with a drawn
        identity's seed unless the profile names them, its detail fitted to the same screen."""
        check_look(self._looks, look)
        update: dict[str, Any] = {}
        for name, value in look.items():
            if value == self._look[name]:
                continue
            if name == "hair":
                update["hair"] = value
            else:
                seed = chosen_seed(value)
                update["identity"] = None if seed is None else IdentitySeed(seed=seed)
        other = NurbsAnimator(self.config.model_copy(update=update), self.context)
        other.set_pixel_size(self._pixel_size)
        return other

    def _identity_name(self) -> str:
        identity = self.config.identity
        if identity is None:
            return OWN_FACE
        return f"seed {identity.seed}" if isinstance(identity, IdentitySeed) else PROFILE_FACE

    # --- GpuFace (pipeline/capabilities.py): the face for the web page ---------------------
    def gpu_model(self, view: dict[str, Any], occlusion: list[np.ndarray] | None) -> bytes:
        """The model as the page reads it, once (plugins/nurbs/gpu.py)."""
        from .gpu import gpu_model

        return gpu_model(self, view, occlusion)

    def gpu_frame(self, weights: dict[str, float]) -> np.ndarray:
        """A frame's numbers for the page; the layout is built on first use."""
        if self._gpu_layout is None:
            from .gpu import FrameLayout

            self._gpu_layout = FrameLayout(self)
        return self._gpu_layout.values(weights)

    def weights_at(self, time: float) -> dict[str, float]:
        """The channel values the pose at `time` uses (zeros without a track)."""
        if self._track is None or self._values is None:
            return {}
        values = self._track.sample(time, out=self._values)
        return {name: float(values[i]) for name, i in self._channel_index.items()}

    def pose(self, weights: dict[str, float]) -> np.ndarray:
        """The head's control net (n, m, 3) for channel weights."""
        if self.rig is not None:
            arkit = self.rig.lids(self.rig.arkit_weights(weights))
            return self.rig.net(self.rig.skin_pose(arkit), 0).copy()
        vw = np.array([weights.get(n, 0.0) for n in self.viseme_names])
        ew = np.array([weights.get(n, 0.0) for n in self.emotion_names])
        if self.config.blend == "midpoint":
            net = self._midpoint(vw, ew)
        else:
            closure = sum(weights.get(n, 0.0) for n in self.closure_names)
            net = weighted_pose(
                self.base,
                vw,
                self.viseme_deltas,
                ew,
                self.emotion_deltas,
                closure,
                self.closure_mask,
                out=self._pose,
            )
        breath = weights.get("breath", 0.0)
        if breath:
            net = net + breath * self.breath_delta.reshape(self.shape)
        return net

    def _midpoint(self, vw: np.ndarray, ew: np.ndarray) -> np.ndarray:
        """Definition 3: each active target morphed by its weight; the strongest viseme dominates."""
        flat = self.base.reshape(-1)
        nets, strength = [], []
        for w, d in zip(np.r_[vw, ew], np.vstack([self.viseme_deltas, self.emotion_deltas]), strict=False):
            if w > _ACTIVE and np.any(d):
                nets.append(flat + w * d)
                strength.append(w)
        if not nets:
            return self.base.copy()
        n_vis = int(np.sum((vw > _ACTIVE) & np.any(self.viseme_deltas, axis=1))) if len(vw) else 0
        candidates = range(n_vis) if n_vis else range(len(nets))
        dominant = max(candidates, key=lambda k: strength[k])
        order = [dominant] + [k for k in range(len(nets)) if k != dominant]
        stacked = np.stack([nets[k] for k in order]).reshape(len(nets), -1, 3)
        return midpoint_blend(stacked).reshape(self.shape)

    def mesh_at(self, time: float) -> Mesh:
        self.topology()  # which rows of an adaptive part's grid are drawn
        weights = self.weights_at(time)
        if self.rig is not None:
            return self._rigged_mesh(weights, time)
        gaze = (weights.get("gaze_x", 0.0), weights.get("gaze_y", 0.0))
        upper, lower = self._lid_angles(weights)
        degrees = self.jaw_degrees(weights)
        vertices = []
        for part in self.model.parts:
            if part.kind == "head":
                grid = self._tess[part.name].evaluate(self.pose(weights), out=self._grid(part.name))
                out = self._drawn_rows(part.name, grid)
            elif part.kind == "eye":
                out = self._moved(part, gaze, partial(self._eye_net, part, *gaze))
            elif part.kind == "lid":
                side = upper if part.params["side"] == "upper" else lower
                margin = side[part.params["eye"]]
                out = self._moved(part, margin, partial(lid_net, part.params, margin))
            elif part.kind == "jaw":
                out = self._moved(part, degrees, partial(self._jaw_net, part, degrees))
            else:
                out = self._static[part.name]
            vertices.append(out)
        return self._posed_mesh(vertices, head_matrix(weights), time)

    def _rigged_mesh(self, weights: dict[str, float], time: float) -> Mesh:
        """ARKit-rigged model: skin nets and meshes from the ARKit weights, each eye turned by
        its eyeLook weights (which gaze_x and gaze_y drive too), seams welded on the posed nets."""
        rig = self.rig
        assert rig is not None
        arkit = rig.arkit_weights(weights)
        lids = rig.lids(arkit)
        pose = rig.skin_pose(lids)
        vertices, skin = [], 0
        for part in self.model.parts:
            if part.kind in ("head", "skin"):
                net = rig.net(pose, skin)
                skin += 1
                vertices.append(self._tess[part.name].evaluate(net, out=self._grid(part.name)))
            elif part.kind == "mesh":
                vertices.append(rig.mesh_vertices(part, arkit, self._reduced.get(part.name)))
            elif part.kind == "eye":
                turn = rig.eye_turn(arkit, "L" if part.params["centre"][0] > 0 else "R")
                vertices.append(self._moved(part, turn, partial(self._eye_net, part, *turn)))
            else:
                vertices.append(self._static[part.name])
        for (slot, _, weld), (base, rows, frames) in zip(self._welds, self._weld_frames, strict=True):
            frame = base + lids[rows] @ frames if len(rows) else base
            weld.apply_frame(vertices[slot], frame.reshape(-1, 3, 3))
        vertices = [self._drawn_rows(p.name, v) for p, v in zip(self.model.parts, vertices, strict=True)]
        return self._posed_mesh(vertices, head_matrix(weights), time)

    def _posed_mesh(self, vertices: list[np.ndarray], model: np.ndarray, time: float) -> Mesh:
        """The frame's mesh; the body's parts (a bust) under the inverse of the head's matrix,
        so that they stay where they are while the head sways and turns on the neck."""
        if self._body and not np.array_equal(model, _IDENTITY):
            inverse = np.linalg.inv(model.astype(np.float64))
            turn, shift = inverse[:3, :3].T.astype(np.float32), inverse[:3, 3].astype(np.float32)
            for slot in self._body:
                rest = vertices[slot]
                still = np.empty_like(rest)
                still[:, :3] = rest[:, :3] @ turn + shift
                still[:, 3:] = rest[:, 3:] @ turn
                vertices[slot] = still
        return Mesh(tuple(vertices), model=model, time=time)

    def _grid(self, name: str) -> np.ndarray:
        """Where a skin part's grid is evaluated: the animator's own for an adaptive part (only
        its drawn rows leave), a new array otherwise (it is the frame's)."""
        grid = self._grids.get(name)
        return grid if grid is not None else np.empty((self._tess[name].vertex_count, 6), np.float32)

    def _drawn_rows(self, name: str, grid: np.ndarray) -> np.ndarray:
        rows = self._drawn.get(name)
        return grid if rows is None else np.take(grid, rows, axis=0)

    def _moved(self, part: Part, pose: object, net: Callable[[], np.ndarray]) -> np.ndarray:
        """The part's vertices at `pose` (gaze, lid margin, jaw angle), evaluated only when it
        changed: eyes, lids and the jaw are mostly still, and the same frozen array tells the
        renderer that nothing needs uploading."""
        cached = self._evaluated.get(part.name)
        if cached is not None and cached[0] == pose:
            return cached[1]
        tess = self._tess[part.name]
        out = _frozen(tess.evaluate(net(), out=np.empty((tess.vertex_count, 6), np.float32)))
        self._evaluated[part.name] = (pose, out)
        return out

    def jaw_degrees(self, weights: dict[str, float]) -> float:
        """How far the jaw is open: the targets' jaw angles, weighted as their displacements are."""
        vw = np.array([weights.get(n, 0.0) for n in self.viseme_names])
        ew = np.array([weights.get(n, 0.0) for n in self.emotion_names])
        closure = min(1.0, sum(weights.get(n, 0.0) for n in self.closure_names))
        emotion = float(ew @ self.emotion_jaw) if len(ew) else 0.0
        if self.config.blend == "weighted":
            emotion *= 1.0 - closure  # closure holds the jaw too
        return (float(vw @ self.viseme_jaw) if len(vw) else 0.0) + emotion

    def _jaw_net(self, part: Part, degrees: float) -> np.ndarray:
        if degrees == 0.0:
            return part.control
        hinge = np.asarray(part.params.get("hinge", self.model.info.get("jaw_hinge", (0.0, 0.0, 0.0))))
        r = rotation((1, 0, 0), np.radians(degrees))
        return (part.control - hinge) @ r.T + hinge

    def _eye_net(self, part: Part, gaze_x: float, gaze_y: float) -> np.ndarray:
        if gaze_x == 0.0 and gaze_y == 0.0:
            return part.control
        centre = np.asarray(part.params["centre"])
        r = rotation((0, 1, 0), gaze_x) @ rotation((1, 0, 0), -gaze_y)
        return (part.control - centre) @ r.T + centre

    def _lid_angles(self, weights: dict[str, float]) -> tuple[dict[str, float], dict[str, float]]:
        ew = np.array([weights.get(n, 0.0) for n in self.emotion_names])
        offset = ew @ self.emotion_lids if len(ew) else np.zeros(2)
        blink = float(np.clip(weights.get("blink", 0.0), 0.0, 1.0))
        look = np.degrees(weights.get("gaze_y", 0.0))
        upper: dict[str, float] = {}
        lower: dict[str, float] = {}
        for part in self.model.parts:
            if part.kind != "lid":
                continue
            p = part.params
            i = 0 if p["side"] == "upper" else 1
            opened = p["open"] + offset[i] + 0.6 * look
            value = opened + (p["closed"] - opened) * blink
            (upper if i == 0 else lower)[p["eye"]] = float(value)
        return upper, lower


def _skin_size(part: Part, tessellation: int) -> int:
    """Vertices per side of a skin surface: the animator's tessellation times the part's share."""
    return max(4, round(tessellation * float(part.params.get("tessellation", 1.0))))


def _frozen(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array


def head_matrix(weights: dict[str, float]) -> np.ndarray:
    """Model matrix: yaw (toward +x), pitch (up), roll, about the top of the neck."""
    r = (
        rotation((0, 1, 0), weights.get("head_yaw", 0.0))
        @ rotation((1, 0, 0), -weights.get("head_pitch", 0.0))
        @ rotation((0, 0, 1), weights.get("head_roll", 0.0))
    )
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = PIVOT - r @ PIVOT
    return m.astype(np.float32)


def resolve_model(name: str, context: BuildContext) -> HeadModel:
    """A registered face model by name, else a path; ConfigError naming what is installed."""
    registry = context.registry
    if registry is not None and name in registry.items.get("face_model", {}):
        factory = registry.get("face_model", name).factory
        found = factory() if callable(factory) else factory
        return found if isinstance(found, HeadModel) else load_model(Path(found))
    if name in builtin_model_paths():
        return load_model(builtin_model_paths()[name])
    path = context.resolve(name)
    if path.suffix == ".npz" or path.exists():
        return load_model(path)
    installed = (
        sorted(registry.items.get("face_model", {}))
        if registry is not None
        else sorted(builtin_model_paths())
    )
    raise ConfigError(f"animator.model: unknown face model '{name}' (installed: {', '.join(installed)})")
