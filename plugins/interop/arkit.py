"""ARKit blendshape curves read from other tools (Live Link Face, MediaPipe), in ICT's names.

The fitted head (`animator.model: ict`) has ICT's 53 ARKit channels under ICT's names
(`eyeBlink_L`, `jawOpen`, `browInnerUp_R` ...) and ARKit's `tongueOut` (tools/tongue.py),
and a FaceTrack channel with such a name drives the face directly. Both readers give `Curves`: one row of weights per frame.
Name policy (docs/interop.md): `EyeBlinkLeft`/`eyeBlinkLeft` -> `eyeBlink_L`; ARKit's
one-sided `browInnerUp` and `cheekPuff` set both of ICT's sides; MediaPipe's `_neutral`
has no target and is dropped; any other name is dropped with one
warning per file. A weight must be a finite number in 0..1 (up to 0.001 outside is
rounding and is clipped); times must not go backwards.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from mimika.pipeline.api import ConfigError

from .common import number

if TYPE_CHECKING:  # numpy loads when a file is read, not with the format registry
    import numpy as np

log = logging.getLogger("mimika.plugins.interop")

ICT_CHANNELS: tuple[str, ...] = (
    "browDown_L", "browDown_R", "browInnerUp_L", "browInnerUp_R", "browOuterUp_L", "browOuterUp_R",
    "cheekPuff_L", "cheekPuff_R", "cheekSquint_L", "cheekSquint_R", "eyeBlink_L", "eyeBlink_R",
    "eyeLookDown_L", "eyeLookDown_R", "eyeLookIn_L", "eyeLookIn_R", "eyeLookOut_L", "eyeLookOut_R",
    "eyeLookUp_L", "eyeLookUp_R", "eyeSquint_L", "eyeSquint_R", "eyeWide_L", "eyeWide_R",
    "jawForward", "jawLeft", "jawOpen", "jawRight", "mouthClose", "mouthDimple_L", "mouthDimple_R",
    "mouthFrown_L", "mouthFrown_R", "mouthFunnel", "mouthLeft", "mouthLowerDown_L", "mouthLowerDown_R",
    "mouthPress_L", "mouthPress_R", "mouthPucker", "mouthRight", "mouthRollLower", "mouthRollUpper",
    "mouthShrugLower", "mouthShrugUpper", "mouthSmile_L", "mouthSmile_R", "mouthStretch_L",
    "mouthStretch_R", "mouthUpperUp_L", "mouthUpperUp_R", "noseSneer_L", "noseSneer_R", "tongueOut",
)  # fmt: skip
"""The fitted head's ARKit targets, in ICT's names (plugins/nurbs/models/ict.npz): ICT's 53 and
the tongueOut it lacks (tools/tongue.py; its tongueUp is no ARKit name)."""

DROPPED = frozenset({"_neutral"})
"""ARKit/MediaPipe names the head has no target for: dropped without a warning."""

WEIGHT_SLACK = 1e-3
"""How far outside 0..1 a weight may be and still count as rounding (it is clipped)."""

_KNOWN = frozenset(ICT_CHANNELS)


def ict_names(name: str) -> tuple[str, ...]:
    """The ICT channels an ARKit name sets: () for a dropped or unknown name."""
    name = name.strip()
    if not name:
        return ()
    if name in _KNOWN:
        return (name,)
    camel = name[0].lower() + name[1:]
    if camel in DROPPED or name in DROPPED:
        return ()
    for suffix, side in (("Left", "_L"), ("Right", "_R")):
        if camel.endswith(suffix) and camel[: -len(suffix)] + side in _KNOWN:
            return (camel[: -len(suffix)] + side,)
    if camel in _KNOWN:
        return (camel,)
    both = (camel + "_L", camel + "_R")  # ARKit's browInnerUp and cheekPuff are one-sided
    return both if all(b in _KNOWN for b in both) else ()


def is_dropped(name: str) -> bool:
    name = name.strip()
    return bool(name) and (name[0].lower() + name[1:]) in DROPPED


@dataclass(frozen=True)
class Curves:
    """Per-frame ARKit weights: `times` (n,) seconds from the take's start, never decreasing;
    `weights[channel]` (n,) in 0..1 for each ICT channel the file has."""

    times: np.ndarray
    weights: dict[str, np.ndarray]
    source: str = ""

    @property
    def duration(self) -> float:
        return float(self.times[-1]) if len(self.times) else 0.0


def weight(value: object, where: str, name: str) -> float:
    """A curve value: a finite number in 0..1 (clipped within WEIGHT_SLACK)."""
    value = number(value, where, name)
    if not -WEIGHT_SLACK <= value <= 1.0 + WEIGHT_SLACK:
        raise ConfigError(f"{where}: {name} is {value:g}, outside 0..1")
    return min(1.0, max(0.0, value))


def warn_unknown(path: Path, names: Iterable[str]) -> None:
    unknown = sorted(set(names))
    if unknown:
        log.warning(
            "%s: %d channel(s) that are not ARKit blendshapes ignored: %s",
            path,
            len(unknown),
            ", ".join(unknown[:8]) + (" ..." if len(unknown) > 8 else ""),
        )


def build_curves(path: Path, times: list[float], rows: list[dict[str, float]]) -> Curves:
    """Curves from per-frame {ICT channel: weight}; a channel a frame lacks is 0 there."""
    import numpy as np

    if not times:
        raise ConfigError(f"{path}: no frames")
    channels = [c for c in ICT_CHANNELS if any(c in row for row in rows)]
    weights = {c: np.array([row.get(c, 0.0) for row in rows]) for c in channels}
    return Curves(np.asarray(times, dtype=np.float64), weights, str(path))
