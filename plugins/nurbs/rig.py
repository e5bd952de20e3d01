"""ARKit-channel rig for a fitted head (model: ict): channel weights -> posed skin nets and meshes.

The model's targets are ICT's 53 ARKit blendshapes (and tools/tongue.py's tongueOut and
tongueUp), each a sparse displacement of the
skin surfaces' control points (their nets concatenated in part order) plus vertex
deltas of the mesh parts (teeth, gums, lashes). The mapper's visemes and emotions
become ARKit weights through a recipe table (recipes.yaml); ARKit channels in the
track (from Live Link Face or MediaPipe curves) add to them directly; blink drives
eyeBlink and gaze the eyeLook channels. The pose is then the paper's weighted
morphing (eq. 11) over the ARKit targets.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import yaml

from mimika.pipeline.api import EXPRESSIONS, VISEMES, ConfigError

from .decimate import Reduction
from .model import HeadModel, Part

RECIPES = Path(__file__).resolve().parent / "recipes.yaml"


SKIN_KINDS = ("head", "skin")
GAZE_FULL = 0.44  # radians of gaze at which eyeLook* reaches 1 (about 25 degrees)
_YIELD = ("mouth", "jaw")  # channels an emotion gives up to a lip closure
BLINK_REACH = 1.3
"""eyeBlink's displacement is scaled by this: the fitted lid margins (trimmed where the fit
folded) stop about a millimetre short of meeting at ICT's own blink; past it the upper lid
tucks behind the lower one and the eye is shut."""


def neutral_mesh(part: Part) -> np.ndarray:
    """(N, 6) a mesh part's neutral positions and normals."""
    return np.concatenate([part.control.reshape(-1, 3), part.arrays["normals"]], axis=1)


def load_recipes(path: Path, arkit: list[str]) -> tuple[dict[str, dict[str, float]], tuple[str, ...]]:
    """Channel (viseme or emotion) -> {ARKit name: weight}; a name without a side sets both."""
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"animator.recipes: file '{path}' does not exist") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"animator.recipes: '{path}' is not valid YAML ({exc})") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping with 'visemes' and 'emotions'")
    known = set(arkit)
    out: dict[str, dict[str, float]] = {}
    for section, names in (("visemes", VISEMES), ("emotions", EXPRESSIONS)):
        table = data.get(section) or {}
        if not isinstance(table, dict):
            raise ConfigError(f"{path}: {section}: expected a mapping")
        for channel, recipe in table.items():
            if channel not in names:
                raise ConfigError(
                    f"{path}: {section}.{channel}: unknown {section[:-1]} (known: {', '.join(names)})"
                )
            if not isinstance(recipe or {}, dict):
                raise ConfigError(
                    f"{path}: {section}.{channel}: expected a mapping of ARKit names to weights"
                )
            out[channel] = {}
            for name, weight in (recipe or {}).items():
                sides = [name] if name in known else [f"{name}_L", f"{name}_R"]
                if not all(s in known for s in sides):
                    raise ConfigError(
                        f"{path}: {section}.{channel}.{name}: not an ARKit channel of this model"
                    )
                if not isinstance(weight, (int, float)):
                    raise ConfigError(f"{path}: {section}.{channel}.{name}: weight must be a number")
                for s in sides:
                    out[channel][s] = float(weight)
    closures = tuple(data.get("closures") or ())
    return out, closures


class ArkitRig:
    """Dense per-frame posing of every skin net and mesh part from ARKit weights."""

    def __init__(self, model: HeadModel, recipes: Path = RECIPES) -> None:
        self.names = [t.name for t in model.targets.values() if t.kind == "arkit"]
        self.index = {n: k for k, n in enumerate(self.names)}
        self.skin = [p for p in model.parts if p.kind in SKIN_KINDS]
        sizes = [p.control.shape[0] * p.control.shape[1] for p in self.skin]
        self.offsets = np.cumsum([0, *sizes])
        self.base = np.concatenate([p.control.reshape(-1, 3) for p in self.skin]).reshape(-1)
        self.deltas = np.zeros((len(self.names), self.base.size))
        self.meshes = {p.name: p for p in model.parts if p.kind == "mesh"}
        self.mesh_deltas = {
            name: np.zeros((len(self.names), p.control.shape[0] * 3), np.float32)
            for name, p in self.meshes.items()
        }
        for k, name in enumerate(self.names):
            t = model.targets[name]
            self.deltas[k].reshape(-1, 3)[t.index] = t.delta
            if name.startswith("eyeBlink"):
                self.deltas[k] *= BLINK_REACH
            for part, (index, delta) in t.meshes.items():
                self.mesh_deltas[part][k].reshape(-1, 3)[index] = delta
        recipe, closures = load_recipes(recipes, self.names)
        self.channels = [c for c in (*VISEMES, *EXPRESSIONS) if c in recipe]
        self.mix = np.zeros((len(self.channels), len(self.names)))
        for i, c in enumerate(self.channels):
            for name, w in recipe[c].items():
                self.mix[i, self.index[name]] = w
        self.closures = [c for c in closures if c in self.channels]
        self.emotion_rows = np.array([c in EXPRESSIONS for c in self.channels])
        self.yields = np.array([n.startswith(_YIELD) for n in self.names])
        self._pose = np.empty_like(self.base)
        self._lid_channels = {
            side: [
                k for n, k in self.index.items() if n.startswith(("eyeLook", "eyeWide")) and n.endswith(side)
            ]
            for side in ("L", "R")
        }

    def arkit_weights(self, weights: dict[str, float]) -> np.ndarray:
        """The ARKit weights (0..1) for the track's channel values."""
        cw = np.array([weights.get(c, 0.0) for c in self.channels])
        closure = min(1.0, sum(weights.get(c, 0.0) for c in self.closures))
        speech = (cw * ~self.emotion_rows) @ self.mix
        emotion = (cw * self.emotion_rows) @ self.mix
        if closure > 0.0:
            emotion = emotion * np.where(self.yields, 1.0 - closure, 1.0)
        w = speech + emotion
        for name, k in self.index.items():
            if name in weights:
                w[k] += weights[name]
        blink = weights.get("blink", 0.0)
        if blink:
            for side in ("eyeBlink_L", "eyeBlink_R"):
                w[self.index[side]] += blink
        self._gaze(w, weights.get("gaze_x", 0.0), weights.get("gaze_y", 0.0))
        return np.clip(w, 0.0, 1.0)

    def _gaze(self, w: np.ndarray, gx: float, gy: float) -> None:
        """gaze_x > 0 turns the eyes toward +x, the head's left: the left eye looks out."""
        x, y = gx / GAZE_FULL, gy / GAZE_FULL
        pairs = (
            ("eyeLookOut_L", x), ("eyeLookIn_R", x), ("eyeLookIn_L", -x), ("eyeLookOut_R", -x),
            ("eyeLookUp_L", y), ("eyeLookUp_R", y), ("eyeLookDown_L", -y), ("eyeLookDown_R", -y),
        )  # fmt: skip
        for name, value in pairs:
            if value > 0 and name in self.index:
                w[self.index[name]] += value

    def lids(self, arkit: np.ndarray) -> np.ndarray:
        """The weights for posing the skin: on each side, the channels that open or move the lids
        (eyeLook*, eyeWide) yield to that side's eyeBlink, so a closed lid stays closed while the
        eye looks up (eyeLookUp held the upper lid a sliver open) or down (eyeLookDown pushed it
        past the lower lid) or the face is surprised (eyeWide); the eyeball still turns."""
        out = arkit.copy()
        for side in ("L", "R"):
            k = self.index.get(f"eyeBlink_{side}")
            if k is None or arkit[k] <= 0.0:
                continue
            for name in self._lid_channels[side]:
                out[name] *= 1.0 - arkit[k]
        return out

    def eye_turn(self, arkit: np.ndarray, side: str) -> tuple[float, float]:
        """(toward +x, up) radians for the eye on `side` ("L" at +x, "R"), from its eyeLook
        weights: ICT's eyeLook targets move only the lids (its eyeballs turn in its own rig),
        so the eyeball turns by GAZE_FULL at weight 1, whether the weight came from gaze_x /
        gaze_y or from ARKit curves in the track."""

        def w(name: str) -> float:
            k = self.index.get(f"eyeLook{name}_{side}")
            return 0.0 if k is None else float(arkit[k])

        # +x is the head's left: the left eye looks out toward it, the right eye in
        across = w("Out") - w("In") if side == "L" else w("In") - w("Out")
        return GAZE_FULL * across, GAZE_FULL * (w("Up") - w("Down"))

    def skin_pose(self, arkit: np.ndarray) -> np.ndarray:
        """All skin nets, flat (P * 3,): base + sum w_k d_k (eq. 11)."""
        np.copyto(self._pose, self.base)
        active = np.flatnonzero(arkit > 1e-4)
        if active.size:
            self._pose += arkit[active] @ self.deltas[active]
        return self._pose

    def net(self, pose: np.ndarray, k: int) -> np.ndarray:
        part = self.skin[k]
        return pose[3 * self.offsets[k] : 3 * self.offsets[k + 1]].reshape(part.control.shape)

    def mesh_vertices(self, part: Part, arkit: np.ndarray, reduction: Reduction | None = None) -> np.ndarray:
        """(N, 6) float32: the mesh's posed positions and its neutral normals (of its
        decimation, where one is given: its deltas are the decimation's own)."""
        if reduction is not None:
            neutral, deltas = reduction.neutral, reduction.target_deltas
        else:
            neutral, deltas = neutral_mesh(part), self.mesh_deltas[part.name]
        out = np.array(neutral, np.float32)
        active = np.flatnonzero(arkit > 1e-4)
        if active.size:
            moved = arkit[active].astype(np.float32) @ deltas[active]
            out[:, :3] += moved.reshape(-1, 3)
        return out


def identity_coefficients(spec: list[float] | int, available: int, name: str) -> np.ndarray:
    """ICT identity coefficients: given, or `seed: N` drawn from a standard normal (as ICT's
    sample_random.py does), one per identity shape the model keeps."""
    if available == 0:
        raise ConfigError(f"animator.identity: model '{name}' has no identity shapes")
    if isinstance(spec, int):
        return np.random.default_rng(spec).standard_normal(available)
    coefficients = np.asarray(spec, dtype=np.float64)
    if len(coefficients) > available:
        raise ConfigError(
            f"animator.identity: {len(coefficients)} coefficients, but model '{name}' has {available} identity shapes"
        )
    return coefficients


def apply_identity(model: HeadModel, coefficients: np.ndarray) -> HeadModel:
    """The model with every part moved to an identity: skin nets and meshes by their fitted
    identity displacements, eyeballs by their centres' shift; the targets stay as they are
    (ICT's expressions are deltas that apply to every identity)."""
    parts = []
    for part in model.parts:
        shapes = part.arrays.get("identities")
        if shapes is None or len(shapes) == 0:
            parts.append(part)
            continue
        c = coefficients[: len(shapes)]
        shift = np.tensordot(c, shapes[: len(c)].astype(np.float64), axes=1)
        if part.kind == "eye":
            centre = (np.asarray(part.params["centre"]) + shift).tolist()
            parts.append(
                replace(part, control=part.control + shift, params={**part.params, "centre": centre})
            )
        else:
            parts.append(replace(part, control=part.control + shift.reshape(part.control.shape)))
    return replace(model, parts=parts)
