"""The compiled support margins (judge/support_kernel.py) against their numpy twin
(support_margins_many(compiled=False)) and against one support_polygon + signed_margin per
configuration, on seeded configurations of every kind: raised, resting, curled, upper
joints on the ground, held contact heights, near-collinear and non-finite sets."""

from __future__ import annotations

import numpy as np
import pytest

from snake_head_planner.judge import stability
from snake_head_planner.judge.stability import signed_margin, support_margins_many, support_polygon
from snake_head_planner.model import compiled
from snake_head_planner.model.kinematics import chain_points

pytestmark = pytest.mark.skipif(not compiled.available("support margins", stability.warm_support_kernel),
                                reason="numba cannot build the support margins here (the numpy path runs)")


def _reference(robot, pts, xy, height):
    return np.array([signed_margin(support_polygon(robot, p, height), x) for p, x in zip(pts, xy)])


def _configurations(robot, rng, n):
    """(n, 18, 3) chain points: random joints of three spreads, some upper points laid on the
    ground (within the contact height, or exactly at z = 0), a few moved base frames."""
    q = rng.normal(size=(n, robot.n_joints)) * rng.choice([0.05, 0.4, 1.2], size=(n, 1))
    pts = chain_points(robot, q)
    laid = rng.random((n, pts.shape[1])) < 0.15
    laid[:, : robot.n_base_links + 1] = False
    pts[..., 2] = np.where(laid, rng.choice([0.0, 1e-4, -1e-5], size=laid.shape), pts[..., 2])
    return pts


def test_the_kernel_equals_its_numpy_twin_and_one_hull_per_configuration(robot):
    rng = np.random.default_rng(11)
    pts = _configurations(robot, rng, 1500)
    com_like = pts[:, : robot.n_base_links + 1, :2].mean(axis=1)
    xy = com_like[:, None, :] + rng.normal(scale=0.15, size=(pts.shape[0], 4, 2))
    for height in (stability.CONTACT_HEIGHT, np.where(np.arange(pts.shape[1]) % 3 == 0, 2e-3, 1e-4)):
        fast = support_margins_many(robot, pts, xy, height)
        twin = support_margins_many(robot, pts, xy, height, compiled=False)
        ref = _reference(robot, pts, xy, height)
        np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-15)
        np.testing.assert_allclose(twin, ref, rtol=0, atol=1e-15)
        assert (fast > 0).any() and (fast < 0).any()


def test_each_configuration_may_hold_its_own_contact_heights(robot):
    rng = np.random.default_rng(3)
    pts = _configurations(robot, rng, 200)
    xy = pts[:, :1, :2] + rng.normal(scale=0.1, size=(200, 2, 2))
    heights = rng.choice([1e-4, 2e-3], size=pts.shape[:2])
    fast = support_margins_many(robot, pts, xy, heights)
    ref = np.array([signed_margin(support_polygon(robot, p, h), x) for p, h, x in zip(pts, heights, xy)])
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-15)


def test_degenerate_sets_are_left_to_support_polygon(robot):
    """A straight base alone (a segment: minus the distance), a base with one point 1e-12 m off
    its line, and an upper joint on a base edge's line all follow support_polygon exactly;
    a NaN point raises as support_polygon does."""
    straight = chain_points(robot, np.zeros((1, robot.n_joints)))
    straight[..., robot.n_base_links + 1:, 2] = 0.5  # everything above the base raised
    bent = straight.copy()
    bent[0, 3, 1] += 1e-12
    on_edge = chain_points(robot, np.full((1, robot.n_joints), 0.3))
    on_edge[0, -1] = [0.5 * (on_edge[0, 0, 0] + on_edge[0, 1, 0]), 0.5 * (on_edge[0, 0, 1] + on_edge[0, 1, 1]), 0.0]
    pts = np.concatenate((straight, bent, on_edge))
    xy = np.array([[[0.1, 0.02], [0.3, 0.0]]] * 3)
    ref = _reference(robot, pts, xy, stability.CONTACT_HEIGHT)
    np.testing.assert_array_equal(support_margins_many(robot, pts, xy), ref)
    assert (support_margins_many(robot, pts[:2], xy[:2]) <= 0).all()  # a segment has no inside
    bad = pts.copy()
    bad[1, 4, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        support_margins_many(robot, bad, xy)
