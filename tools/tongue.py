"""Tongue targets for the fitted head (issue 26): ICT moves the tongue only with the jaw.

ICT-FaceKit's 53 expressions have no tongue shape (ARKit's tongueOut is not among them), so
the mouth shows a tongue lying still behind the lower teeth whatever is said. Two targets
are added here, as vertex deltas of the gums-and-tongue mesh like ICT's own:
- tongueOut (ARKit's name): the front of the tongue slides forward and a little up, its tip
  between the teeth (TH);
- tongueUp: the tip rises to the ridge behind the upper teeth (DD, nn; the recipes' "t d n").
The tongue is found in ICT's mesh as what moves with the lower jaw (jawOpen) and lies away
from the teeth (the lower gums hug them), above the floor of the mouth; each target's
weight falls off smoothly from the tip backwards, so the tongue bends rather than breaks.
"""

from __future__ import annotations

import numpy as np

from mimika.plugins.nurbs.model import Target
from tools.authoring.authoring import smoothstep

MATERIAL = "M_GumsTongue"
CLEAR_OF_TEETH_M = 0.0035
"""The lower gums lie within this of a tooth; the tongue's surface farther."""
FLOOR = (-0.076, -0.070)
"""Heights (m) over which the tongue's surface rises from the floor of the mouth."""
OUT = (0.0, 0.006, 0.014)
"""tongueOut's displacement of the tip (m): forward past the lower incisors' edge."""
OUT_REACH_M = 0.035
"""How far back from the tip tongueOut moves the tongue (all of it at the tip, none there)."""
UP = (0.0, 0.010, 0.002)
UP_REACH_M = 0.022


def tongue_targets(ict, gums: np.ndarray, teeth: np.ndarray) -> list[Target]:
    """tongueOut and tongueUp as targets moving only the mesh part "gums" (ICT vertices
    `gums`, in its order); `teeth`: the teeth's ICT vertices."""
    points = ict.neutral[gums]
    jaw = np.linalg.norm(ict.expressions[ict.expression_names.index("jawOpen")][gums], axis=1)
    tooth = ict.neutral[teeth]
    clear = np.array([np.min(np.linalg.norm(tooth - p, axis=1)) for p in points]) > CLEAR_OF_TEETH_M
    tongue = (jaw > 0.5 * jaw.max()) & clear
    above = smoothstep(FLOOR[0], FLOOR[1], points[:, 1])
    middle = tongue & (np.abs(points[:, 0]) < 0.005) & (points[:, 1] > FLOOR[1])
    tip = float(points[middle, 2].max())
    targets = []
    for name, move, reach in (("tongueOut", OUT, OUT_REACH_M), ("tongueUp", UP, UP_REACH_M)):
        behind_tip = points[:, 2] <= tip + 0.001  # the floor in front of it stays (under the incisors)
        weight = tongue * behind_tip * above * smoothstep(tip - reach, tip, points[:, 2])
        moved = np.flatnonzero(weight > 1e-3)
        delta = (weight[moved, None] * np.asarray(move)[None, :]).astype(np.float32)
        target = Target(name, "arkit", np.zeros(0, np.int64), np.zeros((0, 3), np.float32))
        target.meshes["gums"] = (moved, delta)
        targets.append(target)
    return targets
