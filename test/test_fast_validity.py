"""The fast state validity agrees with the full check (validity.check_configuration).

States are sampled so that many lie near a boundary: upper joints near the rest pose (links
just leaving the ground, the CoM near the polygon's edge), curled chains (near
self-collision), whole-robot random states, and points bisected between a valid and an
invalid state down to 0.1 mrad of the boundary. The reference is the full check (FCL, hull,
corner-by-corner ground test); obstacles against link_clearances.
"""

from __future__ import annotations

import numpy as np
import pytest

from snake_head_planner.discretize.discretization import rest_joint_positions
from snake_head_planner.judge import collision, validity, validity_kernel
from snake_head_planner.judge.clearance import link_clearances
from snake_head_planner.judge.fast_validity import FastValidity
from snake_head_planner.model.kinematics import link_frames
from snake_head_planner.model.tolerances import JOINT_LIMIT_TOL, TOLERANCE_LENGTH

NEAR = 2e-3  # m: a state this close to a boundary counts as "near" it


def _samples(robot, rng, n):
    """(n, 16) states, four families of a quarter each (see the module docstring)."""
    rest = rest_joint_positions(robot)
    q = np.tile(rest, (n, 1))
    k = n // 4
    scale = rng.uniform(0.0, 1.0, (k, 1)) ** 2
    q[:k, 7:] = rest[7:] + rng.uniform(-1.0, 1.0, (k, 9)) * scale * 1.7  # around rest
    q[k : 2 * k, 7:] = rng.uniform(-1.0, 1.0, (k, 9)) * robot.upper_limits[7:]  # curled
    q[2 * k : 3 * k] = rng.uniform(robot.lower_limits, robot.upper_limits, (k, robot.n_joints))  # anything
    q[2 * k + np.flatnonzero(rng.random(k) < 0.5), :7] = rest[:7]  # half of them on the base arc
    q[3 * k :, 7:] = rest[7:] + rng.uniform(-1.0, 1.0, (n - 3 * k, 9)) * 0.6
    return q


def _bisect_to_boundary(robot, model, q, valid, rng, pairs):
    """States within ~1e-4 rad (joint space) of the validity boundary, from valid/invalid pairs."""
    good, bad = q[valid], q[~valid]
    out = []
    for _ in range(pairs):
        a = good[rng.integers(len(good))].copy()
        b = bad[rng.integers(len(bad))].copy()
        while np.linalg.norm(b - a) > 1e-4:
            m = 0.5 * (a + b)
            if validity.check_configuration(robot, m, model=model).valid:
                a = m
            else:
                b = m
        out += [a, b]
    return np.array(out)


def _reference(robot, model, q, margin):
    """Per state: full-check validity with the CoM margin, and the distance to the nearest boundary."""
    ok, near = [], []
    for row in q:
        v = validity.check_configuration(robot, row, model=model)
        inside = v.joint_limits.ok and not v.self_collision.self_collision and v.ground.ok
        ok.append(inside and v.stability.margin > margin)
        near.append(min(abs(v.self_collision.min_distance), abs(v.ground.upper_min_clearance),
                        abs(v.stability.margin - margin)) < NEAR)
    return np.array(ok), np.array(near)


@pytest.fixture(scope="module")
def states(robot):
    rng = np.random.default_rng(20261215)
    model = collision.SelfCollisionModel(robot)
    q = _samples(robot, rng, 9200)
    rough = np.array([validity.check_configuration(robot, row, model=model).valid for row in q])
    edge = _bisect_to_boundary(robot, model, q, rough, rng, 400)
    return np.vstack((q, edge)), model


@pytest.mark.parametrize("margin", [0.0, 0.005])
def test_agrees_with_the_full_check_on_10000_states(robot, states, margin):
    q, model = states
    assert q.shape[0] >= 10_000
    full, near = _reference(robot, model, q, margin)
    fast = FastValidity(robot, com_margin=margin)
    got = np.array([fast.is_valid(row) for row in q])
    # a good share near a boundary, and both answers well represented
    assert near.mean() > 0.15, near.mean()
    assert 0.1 < full.mean() < 0.9, full.mean()
    assert not np.any(got & ~full), f"{np.sum(got & ~full)} states called valid that the full check refuses"
    # refusing a valid state is allowed only within the round-off slack: in practice never
    assert np.sum(full & ~got) <= 2, np.flatnonzero(full & ~got)


_SPHERES = np.array([[-0.25, 0.1, 0.3, 0.05], [0.1, -0.2, 0.2, 0.08], [0.3, 0.3, 0.1, 0.04]])


@pytest.mark.parametrize("margin, spheres, clear_height", [(0.0, None, None), (0.005, _SPHERES, None),
                                                           (0.005, None, 0.002)])
def test_valid_many_matches_is_valid_on_10000_states(robot, states, margin, spheres, clear_height):
    # the batched form (the motion validator's) is the same check: the same answer for every state,
    # so it inherits is_valid's agreement with the full check; mixed bases and NaN rows in one batch
    q, _ = states
    q = q.copy()
    q[::997] = np.nan
    fast = FastValidity(robot, com_margin=margin, spheres=spheres, clear_height=clear_height)
    single = np.array([fast.is_valid(r) for r in q])
    batched = fast.valid_many(q)
    assert 0.05 < single.mean() < 0.95, single.mean()
    assert np.array_equal(batched, single), np.flatnonzero(batched != single)[:10]
    assert fast.valid_many(q[:0]).shape == (0,)


def test_obstacle_clearance_matches_link_clearances(robot):
    rng = np.random.default_rng(7)
    rest = rest_joint_positions(robot)
    fast_free = FastValidity(robot, com_margin=-1.0)  # the CoM test never refuses here
    clearance = 0.004
    fast = FastValidity(robot, com_margin=-1.0, obstacle_clearance=clearance)
    checked = 0
    for _ in range(400):
        q = rest.copy()
        q[7:] = rng.uniform(-0.8, 0.8, 9)
        if not fast_free.is_valid(q):
            continue
        pts_frames = link_frames(robot, q)
        spheres = np.column_stack((rng.uniform([-0.4, -0.4, 0.0], [0.4, 0.4, 0.4], (3, 3)), rng.uniform(0.02, 0.1, 3)))
        d_min = link_clearances(robot, pts_frames, spheres, TOLERANCE_LENGTH).ds.min()
        if abs(d_min - clearance) < 1e-9:
            continue
        assert fast.is_valid(q, spheres) == (d_min >= clearance), (q, spheres, d_min)
        assert fast_free.is_valid(q, np.empty((0, 4)))
        checked += 1
    assert checked > 100


def test_bad_input_is_invalid_not_an_exception(robot):
    fast = FastValidity(robot)
    rest = rest_joint_positions(robot)
    assert fast.is_valid(rest)
    assert not fast.is_valid(np.full(robot.n_joints, np.nan))
    assert not fast.is_valid(rest[:5])
    beyond = rest.copy()
    beyond[10] = robot.upper_limits[10] + 2 * JOINT_LIMIT_TOL
    assert not fast.is_valid(beyond)
    beyond[10] = robot.upper_limits[10] + 0.5 * JOINT_LIMIT_TOL
    assert fast.is_valid(beyond)
    with pytest.raises(ValueError, match="com_margin"):
        FastValidity(robot, com_margin=float("nan"))


def test_instances_do_not_share_collision_objects(robot):
    a, b = FastValidity(robot), FastValidity(robot)
    assert isinstance(a.model, collision.SelfCollisionModel)
    assert a.model is not b.model
    rest = rest_joint_positions(robot)
    assert a.explain(rest).valid and a.explain(rest).self_collision.min_distance > 0.0


@pytest.mark.parametrize("margin, spheres, clear_height", [(0.0, None, None), (0.005, _SPHERES, None),
                                                           (0.005, None, 0.002), (-1.0, _SPHERES, None)])
def test_compiled_kernel_matches_the_numpy_steps_on_10000_states(robot, states, margin, spheres, clear_height):
    # the compiled path (validity_kernel) against its twin, the numpy steps, state by state and
    # in batches; what the kernel leaves undecided (degenerate polygons) is rare and the twin's
    compiled = FastValidity(robot, com_margin=margin, spheres=spheres, clear_height=clear_height)
    if compiled._kernel is None:
        pytest.skip("numba cannot build the validity kernel here (the numpy steps run)")
    twin = FastValidity(robot, com_margin=margin, spheres=spheres, clear_height=clear_height, compiled=False)
    q, _ = states
    want = np.array([twin.is_valid(r) for r in q])
    assert 0.05 < want.mean() < 0.95, want.mean()
    assert np.array_equal(np.array([compiled.is_valid(r) for r in q]), want)
    assert np.array_equal(compiled.valid_many(q), want)
    codes = validity_kernel.state_codes(q, compiled.spheres, *compiled._kernel)
    assert np.array_equal(codes == validity_kernel.VALID, want & (codes != validity_kernel.UNDECIDED))
    assert np.mean(codes == validity_kernel.UNDECIDED) < 0.01
