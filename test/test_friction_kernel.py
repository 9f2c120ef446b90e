"""The compiled friction check (judge/friction_kernel.py) against its numpy twin
(friction.support / friction_use with compiled=False) on 1,000 seeded motions: small, medium
and large joint steps from near rest, some joints held.

Where the pressure solve is well posed (the reactions sum to the weight) the forces agree to
1e-12 of the weight and the friction use to 1e-11 relative, and every verdict (use > 1) is the
same. A sample whose solve gives up (corners still pulling after its passes: the reactions do
not sum to the weight, a near-singular spread) is ill conditioned, and the two sums' rounding
orders can differ there by far more; those are counted, not compared."""

from __future__ import annotations

import numpy as np
import pytest

from snake_head_planner.discretize.discretization import rest_joint_positions
from snake_head_planner.judge import friction
from snake_head_planner.model import compiled
from snake_head_planner.model.kinematics import link_frames

pytestmark = pytest.mark.skipif(not compiled.available("friction", friction.warm_friction_kernel),
                                reason="numba cannot build the friction kernels here (the numpy path runs)")


def _motion(robot, rng):
    n = int(rng.integers(2, 60))
    q0 = rest_joint_positions(robot) + rng.normal(size=robot.n_joints) * rng.choice([0.0, 0.05, 0.3])
    steps = rng.normal(size=(n, robot.n_joints)) * rng.choice([1e-4, 1e-2, 0.05]) * (rng.random(robot.n_joints) < 0.5)
    return q0 + np.cumsum(steps, axis=0)


def test_the_kernels_follow_the_numpy_twin_on_1000_seeded_motions(robot):
    rng = np.random.default_rng(0)
    weight = robot.total_mass * friction.GRAVITY
    compared = ill = slipping = samples = 0
    for _ in range(1000):
        q = _motion(robot, rng)
        frames = link_frames(robot, q)
        fast, twin = friction.support(robot, frames), friction.support(robot, frames, compiled=False)
        np.testing.assert_array_equal(fast.points, twin.points)
        well = np.abs(twin.forces.sum(axis=1) - weight) < 1e-6 * weight
        ill += int((~well).sum())
        samples += well.size
        np.testing.assert_allclose(fast.forces[well], twin.forces[well], rtol=0, atol=1e-12 * weight)
        a, b = friction.friction_use(robot, q, frames=frames), friction.friction_use(robot, q, frames=frames,
                                                                                    compiled=False)
        np.testing.assert_array_equal(a.use > 1.0, b.use > 1.0)
        np.testing.assert_array_equal(a.travel, b.travel)
        both = well[:-1] & well[1:] & (b.use < 1e6)  # 1e6 and up: a resisting part of one point
        for got, ref in zip(vars(a).values(), vars(b).values()):
            np.testing.assert_allclose(got[both], ref[both], rtol=1e-11, atol=1e-12 * weight)
        compared += int(both.sum())
        slipping += int((b.use > 1.0).sum())
    assert compared > 15_000 and slipping > 1_000  # both verdicts are exercised
    assert ill < 0.01 * samples


def test_a_motion_of_one_sample_or_none_has_no_interval(robot):
    q = rest_joint_positions(robot)[None]
    for path in (True, False):
        use = friction.friction_use(robot, q, compiled=path)
        assert use.use.shape == (0,) and use.travel.shape == (0,)
