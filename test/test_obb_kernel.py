"""The compiled separating-axis gaps (model/obb_kernel.py) against their numpy twin
(primitives.separating_gaps), on 100,000 seeded box pairs of 1,000 states: random, curled,
every other joint straight (parallel faces) and the straight chain."""

from __future__ import annotations

import numpy as np
import pytest

from snake_head_planner.judge import kernel as judge
from snake_head_planner.model import compiled, primitives
from snake_head_planner.model.kinematics import link_frames

pytestmark = pytest.mark.skipif(not compiled.available("separating axes", primitives.warm_obb_kernel),
                                reason="numba cannot build the separating axes here (the numpy path runs)")


def test_the_kernel_follows_the_numpy_twin_on_100000_seeded_pairs(robot):
    rng = np.random.default_rng(6)
    n = 1000
    q = rng.normal(size=(n, robot.n_joints)) * rng.choice([0.05, 0.5, 1.5], size=(n, 1))
    q[::4, ::2] = 0.0
    q[1::4] = 0.0
    frames = link_frames(robot, q)
    half_len = 0.5 * robot.link_lengths
    rot = frames[:, :, :3, :3].reshape(-1, 3, 3)
    centres = (frames[:, :, :3, 3] + frames[:, :, :3, 0] * half_len[:, None]).reshape(-1, 3)
    half = np.tile(np.column_stack((half_len, np.full(robot.n_links, 0.5 * robot.section[0]),
                                    np.full(robot.n_links, 0.5 * robot.section[1]))), (n, 1))
    first = rng.integers(0, n * robot.n_links, 100_000)
    second = (first // robot.n_links) * robot.n_links + rng.integers(0, robot.n_links, first.size)
    fast = primitives.separating_gaps(rot, centres, half, first, second, compiled=True)
    twin = primitives.separating_gaps(rot, centres, half, first, second)
    # near-parallel axes divide by sqrt(sin^2) >= 1e-6: the products' rounding grows to ~1e-13 m
    np.testing.assert_allclose(fast, twin, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(judge.self_free(fast), judge.self_free(twin))
    assert 0.05 < (twin < 0).mean() < 0.5  # overlapping and separated pairs both
