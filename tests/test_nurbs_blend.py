"""Morphing (definitions 1-2) and the paper's midpoint blending (definition 3)."""

from __future__ import annotations

import numpy as np
import pytest

from mimika.plugins.nurbs.blend import midpoint_blend, midpoint_blend_reference, morph_steps, weighted_pose


def test_morph_steps_walk_linearly_and_weighted_morph_stops_part_way() -> None:
    a, b = np.zeros((3, 3)), np.arange(9.0).reshape(3, 3)
    full = morph_steps(a, b, 4)
    assert len(full) == 4
    np.testing.assert_allclose(full[1], b / 2)
    np.testing.assert_allclose(full[-1], b)
    np.testing.assert_allclose(morph_steps(a, b, 5, weight=60)[-1], 0.6 * b)


def test_midpoint_blend_by_hand() -> None:
    # two surfaces: the midpoint; three: midpoints, then the one nearest the first dominant point
    two = midpoint_blend_reference([[(0, 0, 0)], [(2, 0, 0)]])
    assert two == [(1.0, 0.0, 0.0)]
    three = midpoint_blend_reference([[(0, 0, 0)], [(4, 0, 0)], [(0, 2, 0)]])
    # midpoints (2,0,0) and (0,1,0); nearest to (0,0,0) is (0,1,0) -> dominant; result (1, 0.5, 0)
    assert three == [(1.0, 0.5, 0.0)]
    same = midpoint_blend_reference([[(1, 2, 3)], [(1, 2, 3)], [(1, 2, 3)]])
    assert same == [(1.0, 2.0, 3.0)]


@pytest.mark.parametrize("surfaces", [1, 2, 3, 4, 6])
def test_vectorised_midpoint_blend_matches_the_definition(surfaces: int) -> None:
    rng = np.random.default_rng(surfaces)
    points = rng.normal(size=(surfaces, 40, 3))
    points[:, :5] = points[0, :5]  # some control points where all surfaces agree
    points[2:, 5:10] = points[0, 5:10] if surfaces > 2 else points[2:, 5:10]  # only one moved
    points[1:, 10:12] = np.round(points[1:, 10:12])  # ties in distance are possible
    want = np.array(midpoint_blend_reference(points.tolist()))
    got = midpoint_blend(points)
    np.testing.assert_allclose(got, want, atol=1e-12)


def test_weighted_pose_adds_weighted_displacements_and_closure_suppresses_emotions() -> None:
    base = np.zeros((4, 3))
    vis = np.zeros((1, 12))
    vis[0, 0] = 1.0  # point 0 x
    emo = np.zeros((1, 12))
    emo[0, 3:6] = [0.0, 2.0, 0.0]  # point 1 up
    emo[0, 6:9] = [0.0, 1.0, 0.0]  # point 2 up
    got = weighted_pose(base, np.array([0.5]), vis, np.array([1.0]), emo)
    np.testing.assert_allclose(got[:3], [[0.5, 0, 0], [0, 2, 0], [0, 1, 0]])
    mask = np.array([0.0, 1.0, 0.0, 0.0])  # point 1 is in the region the closure dominates
    closed = weighted_pose(base, np.array([1.0]), vis, np.array([1.0]), emo, closure=1.0, closure_mask=mask)
    np.testing.assert_allclose(closed[1], [0, 0, 0])
    np.testing.assert_allclose(closed[2], [0, 1, 0])
    half = weighted_pose(base, np.array([0.5]), vis, np.array([1.0]), emo, closure=0.5, closure_mask=mask)
    np.testing.assert_allclose(half[1], [0, 1, 0])
