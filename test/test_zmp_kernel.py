"""The compiled momentum rates of the ZMP (judge/zmp_kernel.py) against their numpy twin
(zmp_from_link_states(compiled=False)): np.gradient term by term, and the ZMP of 1,000 seeded
motions (uniform and non-uniform sampling, 2 to 300 samples, moving bases)."""

from __future__ import annotations

import numpy as np
import pytest

from snake_head_planner.judge import zmp
from snake_head_planner.model import compiled
from snake_head_planner.model.kinematics import link_centres, link_frames

pytestmark = pytest.mark.skipif(not compiled.available("ZMP", zmp.warm_zmp_kernel),
                                reason="numba cannot build the ZMP kernel here (the numpy path runs)")


def test_the_gradient_is_numpys_bit_for_bit():
    from snake_head_planner.judge.zmp_kernel import gradient

    rng = np.random.default_rng(2)
    for _ in range(1000):
        n = int(rng.integers(2, 40))
        t = np.arange(n) * rng.uniform(1e-4, 0.1) if rng.random() < 0.5 else np.cumsum(rng.uniform(1e-4, 0.1, n))
        f = rng.normal(size=(n, int(rng.integers(1, 12)))) * 10.0 ** rng.integers(-3, 3)
        np.testing.assert_array_equal(gradient(f, t), np.gradient(f, t, axis=0, edge_order=2 if n >= 3 else 1))


def _states(robot, rng):
    n = int(rng.integers(2, 300))
    q = np.cumsum(rng.normal(size=(n, robot.n_joints)) * rng.choice([1e-3, 1e-2, 3e-2]), axis=0)
    dt = rng.choice([1e-3, 5e-3, 2e-2])
    t = np.arange(n) * dt if rng.random() < 0.5 else np.cumsum(rng.uniform(0.2, 1.8, n) * dt)
    base = None
    if rng.random() < 0.2:  # a base sliding and turning over the motion
        base = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
        yaw = np.linspace(0.0, rng.normal(scale=0.3), n)
        base[:, 0, 0], base[:, 0, 1], base[:, 1, 0], base[:, 1, 1] = np.cos(yaw), -np.sin(yaw), np.sin(yaw), np.cos(yaw)
        base[:, :2, 3] = np.linspace(0.0, 1.0, n)[:, None] * rng.normal(scale=0.05, size=2)
    frames = link_frames(robot, q, base)
    return link_centres(robot, frames), frames[..., :3, :3], t


def test_the_zmp_follows_the_numpy_twin_on_1000_seeded_motions(robot):
    rng = np.random.default_rng(4)
    worst = 0.0
    for _ in range(1000):
        c, rot, t = _states(robot, rng)
        args = (robot.link_masses, robot.link_inertias, c, rot, t)
        fast = zmp.zmp_from_link_states(*args, p_z=robot.ground_z)
        twin = zmp.zmp_from_link_states(*args, p_z=robot.ground_z, compiled=False)
        worst = max(worst, float(np.abs(fast - twin).max()))
    # finite differences twice over: the sums' rounding (1e-16 relative) over dt^2 down to 1e-6 s^2
    assert worst < 1e-9


def test_free_fall_and_bad_times_are_refused_on_the_compiled_path(robot):
    c, rot, t = _states(robot, np.random.default_rng(0))
    still_c, still_rot = np.repeat(c[:1], t.size, axis=0), np.repeat(rot[:1], t.size, axis=0)  # dP/dt = 0
    with pytest.raises(ValueError, match="free fall"):
        zmp.zmp_from_link_states(robot.link_masses, robot.link_inertias, still_c, still_rot, t, g=0.0)
    with pytest.raises(ValueError, match="increase strictly"):
        zmp.zmp_from_link_states(robot.link_masses, robot.link_inertias, c, rot, np.zeros_like(t))


def test_link_momenta_equal_the_numpy_momenta():
    """The compiled P and L of link states with velocities (the sim's windows) against
    zmp.momenta's numpy path on 1,200 seeded batches of random rotations and velocities."""
    from snake_head_planner.judge.zmp_kernel import link_momenta

    rng = np.random.default_rng(29)
    for _ in range(1200):
        n_t, n = int(rng.integers(1, 4)), int(rng.integers(1, 18))
        masses = rng.uniform(0.01, 2.0, n)
        a = rng.normal(size=(n, 3, 3))
        inertias = a @ np.swapaxes(a, -1, -2) * 1e-3
        q, _ = np.linalg.qr(rng.normal(size=(n_t, n, 3, 3)))
        com = rng.normal(scale=0.5, size=(n_t, n, 3))
        vel, omega = rng.normal(size=(n_t, n, 3)), rng.normal(scale=3.0, size=(n_t, n, 3))
        p_want, l_want = zmp.momenta(masses, inertias, com, q, vel, omega)
        got = link_momenta(masses, inertias, com, np.ascontiguousarray(q), vel, omega)
        np.testing.assert_allclose(got[:, :3], p_want, rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(got[:, 3:], l_want, rtol=0.0, atol=1e-12)
        p_c, l_c = zmp.momenta(masses, inertias, com, q, vel, omega, compiled=True)
        np.testing.assert_array_equal(np.concatenate((p_c, l_c), axis=1), got)
