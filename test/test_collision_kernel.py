"""The compiled axis distances of the self-collision sweep (judge/collision_kernel.py) against
their numpy twin (SelfCollisionModel.axis_distances(compiled=False)) and against a dense sampling
of the two segments, on seeded states: random, curled, and with parallel axes."""

from __future__ import annotations

import numpy as np
import pytest

from snake_head_planner.judge import collision
from snake_head_planner.judge.collision import SelfCollisionModel
from snake_head_planner.model import compiled
from snake_head_planner.model.kinematics import link_frames

pytestmark = pytest.mark.skipif(not compiled.available("axis distances", collision.warm_collision_kernel),
                                reason="numba cannot build the axis distances here (the numpy path runs)")


def test_the_kernel_follows_the_numpy_twin_on_2000_seeded_states(robot):
    model = SelfCollisionModel(robot)
    rng = np.random.default_rng(8)
    q = rng.normal(size=(2000, robot.n_joints)) * rng.choice([0.05, 0.5, 1.5], size=(2000, 1))
    q[::4, ::2] = 0.0  # every other joint straight: parallel axes for many pairs
    q[1::4] = 0.0  # the straight chain: all axes on one line
    frames = link_frames(robot, q)
    fast, twin = model.axis_distances(frames), model.axis_distances(frames, compiled=False)
    assert fast.shape == twin.shape == (2000, model.pairs.shape[0])
    np.testing.assert_allclose(fast, twin, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(model.axis_distances(frames[7]), fast[7])  # one state, no batch axis
    assert model.axis_distances(frames.reshape(40, 50, *frames.shape[1:])).shape == (40, 50, model.pairs.shape[0])


def test_the_distance_is_the_closest_pair_of_points(robot):
    """Independent of either path: the minimum over 400 x 400 points of the two segments is no
    smaller, and within the sampling step of it."""
    model = SelfCollisionModel(robot)
    rng = np.random.default_rng(1)
    frames = link_frames(robot, rng.normal(size=(20, robot.n_joints)))
    got = model.axis_distances(frames)
    u = np.linspace(0.0, 1.0, 400)
    for s in range(20):
        start = frames[s, :, :3, 3]
        end = start + frames[s, :, :3, 0] * robot.link_lengths[:, None]
        for k in rng.choice(model.pairs.shape[0], 6, replace=False):
            i, j = model.pairs[k]
            a = start[i] + u[:, None] * (end[i] - start[i])
            b = start[j] + u[:, None] * (end[j] - start[j])
            dense = np.linalg.norm(a[:, None] - b[None], axis=-1).min()
            step = max(robot.link_lengths[i], robot.link_lengths[j]) / 399
            assert got[s, k] <= dense + 1e-12 and dense - got[s, k] <= step
