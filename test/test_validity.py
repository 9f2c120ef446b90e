"""Validity of a configuration: joint limits, self-collision (python-fcl), ground, stability.

Expected numbers come from independent computations in the tests: analytic box/box distances,
link boxes built corner by corner from the link frames, hand-weighted centres of mass.
"""

from __future__ import annotations

import math
import subprocess
import sys

import fcl
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from snake_head_planner.discretize.discretization import rest_joint_positions
from snake_head_planner.judge.validity import (
    ConfigurationValidity,
    SelfCollisionModel,
    check_configuration,
    check_ground,
    check_joint_limits,
    ground_clearance,
    link_ground_clearance,
)
from snake_head_planner.model.kinematics import chain_points, link_centres, link_frames
from snake_head_planner.model.robot import load_robot
from snake_head_planner.model.tolerances import CONTACT_TOL, JOINT_LIMIT_TOL


@pytest.fixture(scope="module")
def robot():
    return load_robot()


@pytest.fixture(scope="module")
def model(robot):
    return SelfCollisionModel(robot)


@pytest.fixture(scope="module")
def stable_q(robot):
    """Half-loop base, upper part turned back over it and raised: valid on every count."""
    q = np.zeros(robot.n_joints)
    q[[1, 3, 5]] = math.pi / 3
    q[7], q[8], q[10] = 1.5, 1.5, -0.75
    return q


# ---- FCL box/box against analytic distances ---------------------------------------------------


def _box_distance(size_a, centre_a, size_b, centre_b, rot_b=np.eye(3)):
    req = fcl.DistanceRequest(enable_signed_distance=True)
    a = fcl.CollisionObject(fcl.Box(*size_a), fcl.Transform(np.eye(3), np.asarray(centre_a, float)))
    b = fcl.CollisionObject(fcl.Box(*size_b), fcl.Transform(rot_b, np.asarray(centre_b, float)))
    return fcl.distance(a, b, req, fcl.DistanceResult())


@pytest.mark.parametrize("gap", [0.001, 0.02, 0.3])
def test_fcl_boxes_separated_along_x(gap):
    size = (0.0865, 0.043, 0.043)
    assert _box_distance(size, [0, 0, 0], size, [0.0865 + gap, 0.01, -0.005]) == pytest.approx(gap, abs=1e-12)


@pytest.mark.parametrize("overlap", [0.001, 0.01, 0.02])
def test_fcl_boxes_overlapping_along_x_give_minus_the_depth(overlap):
    size = (0.0865, 0.043, 0.043)
    # Overlap in x smaller than in y (0.043 - 0.005) and z (0.043): the depth is the x overlap.
    d = _box_distance(size, [0, 0, 0], size, [0.0865 - overlap, 0.005, 0.0])
    assert d == pytest.approx(-overlap, abs=1e-9)


def test_fcl_box_corner_distance():
    # Box b turned 45 deg about z, its corner pointing at box a's face across a 0.01 m gap.
    c, s = math.cos(math.pi / 4), math.sin(math.pi / 4)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    half_diag = 0.05 * math.sqrt(2) / 2
    d = _box_distance((0.1, 0.1, 0.1), [0, 0, 0], (0.05, 0.05, 0.05), [0.05 + 0.01 + half_diag, 0, 0], rot)
    assert d == pytest.approx(0.01, abs=1e-9)


# ---- self-collision model ---------------------------------------------------------------------


def test_model_checks_the_120_non_adjacent_pairs(robot, model):
    assert model.pairs.shape == (120, 2)
    assert np.all(model.pairs[:, 1] - model.pairs[:, 0] >= 2)
    assert ("link_1", "link_2") not in model.pair_names


def test_straight_chain_pair_distances_are_the_links_between(robot, model):
    d = model.pair_distances(link_frames(robot, np.zeros(robot.n_joints)))
    lengths = robot.link_lengths
    expected = np.array([lengths[i + 1 : j].sum() for i, j in model.pairs])
    np.testing.assert_allclose(d, expected, atol=1e-12)


def test_straight_chain_has_no_self_collision(robot, model):
    res = model.check(link_frames(robot, np.zeros(robot.n_joints)))
    assert not res.self_collision and res.colliding_pairs == ()
    assert res.min_distance == pytest.approx(0.0865, abs=1e-12)


def test_fold_back_puts_link_4_over_link_1(robot, model):
    # joint_2 = pi: link_3 runs back along link_2 to joint_1, link_4 carries on over link_1,
    # which lies inside it: depth = l_1 (0.0405 m, less than the 0.043 m section). Links 1/3
    # and 2/4 meet face to face at joint_1: touching, allowed.
    q = np.zeros(robot.n_joints)
    q[1] = math.pi
    res = model.check(link_frames(robot, q))
    assert res.self_collision
    assert [(a, b) for a, b, _ in res.colliding_pairs] == [("link_1", "link_4")]
    assert res.colliding_pairs[0][2] == pytest.approx(-robot.link_lengths[0], abs=1e-9)
    d = dict(zip(model.pair_names, model.pair_distances(link_frames(robot, q))))
    assert abs(d[("link_1", "link_3")]) < CONTACT_TOL and abs(d[("link_2", "link_4")]) < CONTACT_TOL


def test_near_fold_makes_links_1_and_3_overlap(robot, model):
    # joint_2 = 2.9 rad: the far end of link_3 crosses joint_1 by
    # (h/2) sin(theta) - l (1 + cos(theta)) along link_2's axis.
    theta = 2.9
    q = np.zeros(robot.n_joints)
    q[1] = theta
    res = model.check(link_frames(robot, q))
    pairs = {(a, b): dist for a, b, dist in res.colliding_pairs}
    assert ("link_1", "link_3") in pairs
    depth = 0.5 * robot.section[0] * math.sin(theta) - robot.link_lengths[1] * (1 + math.cos(theta))
    assert pairs[("link_1", "link_3")] == pytest.approx(-depth, rel=0.05)


def test_flat_spiral_within_limits_collides(robot, model):
    q = np.zeros(robot.n_joints)
    q[1::2] = 1.2  # every yaw joint turned left: the chain spirals into itself on the ground
    assert check_joint_limits(robot, q).ok
    res = model.check(link_frames(robot, q))
    assert res.self_collision and res.min_distance < -0.01


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_pruned_check_equals_brute_force(robot, model, seed):
    q = np.random.default_rng(seed).uniform(-1.73, 1.73, robot.n_joints)
    frames = link_frames(robot, q)
    brute = model.pair_distances(frames)
    res = model.check(frames)
    assert res.min_distance == pytest.approx(brute.min(), abs=1e-12)
    expected = {model.pair_names[k] for k in np.flatnonzero(brute < -CONTACT_TOL)}
    assert {(a, b) for a, b, _ in res.colliding_pairs} == expected
    np.testing.assert_allclose(model.min_distances(frames[None]), [brute.min()], atol=1e-12)


def _qp_distance(half_a, rot_a, centre_a, half_b, rot_b, centre_b):
    """Independent distance of two separated boxes: min |x - y| over both boxes, a convex QP."""
    from scipy.optimize import minimize

    a = np.hstack([rot_a, -rot_b])
    off = centre_a - centre_b
    bounds = [(-v, v) for v in np.concatenate([half_a, half_b])]
    res = minimize(
        lambda x: float(np.sum((a @ x + off) ** 2)),
        np.zeros(6),
        jac=lambda x: 2.0 * a.T @ (a @ x + off),
        bounds=bounds,
        method="L-BFGS-B",
        options={"ftol": 1e-20, "gtol": 1e-14, "maxiter": 1000},
    )
    return math.sqrt(max(res.fun, 0.0))


def _sat_overlap(half_a, rot_a, centre_a, half_b, rot_b, centre_b):
    """Independent penetration depth of two boxes: the least overlap over the 15 separating
    axes (face normals and edge cross products); <= 0 when the boxes are apart."""
    axes = [rot_a[:, i] for i in range(3)] + [rot_b[:, i] for i in range(3)]
    for i in range(3):
        for j in range(3):
            c = np.cross(rot_a[:, i], rot_b[:, j])
            if np.linalg.norm(c) > 1e-9:
                axes.append(c / np.linalg.norm(c))
    d = centre_b - centre_a
    return min(
        float(np.sum(half_a * np.abs(rot_a.T @ u)) + np.sum(half_b * np.abs(rot_b.T @ u)) - abs(d @ u)) for u in axes
    )


def _reference_pair_distances(robot, model, frames):
    w, h = robot.section
    half = [np.array([length / 2, w / 2, h / 2]) for length in robot.link_lengths]
    rot = frames[:, :3, :3]
    centre = link_centres(robot, frames)
    out = []
    for a, b in model.pairs:
        args = (half[a], rot[a], centre[a], half[b], rot[b], centre[b])
        depth = _sat_overlap(*args)
        out.append(-depth if depth > 1e-9 else _qp_distance(*args))
    return np.array(out)


@pytest.mark.parametrize("case", ["straight", "random", "flat_right_angles", "pitch_only"])
def test_pair_distances_match_independent_geometry(robot, model, case):
    # python-fcl's fcl.Box distance alone is 1-7 cm too large for separated boxes with parallel
    # faces (the straight and flat cases): the model must agree with the references anyway.
    rng = np.random.default_rng(5)
    q = np.zeros(robot.n_joints)
    if case == "random":
        q = rng.uniform(-1.73, 1.73, robot.n_joints)
    elif case == "flat_right_angles":
        q[1::2] = rng.choice([0.0, math.pi / 2, -math.pi / 2, 0.5], 8)
    elif case == "pitch_only":
        q[0::2] = rng.choice([0.0, 0.3, -0.3, math.pi / 2], 8)
    frames = link_frames(robot, q)
    expected = _reference_pair_distances(robot, model, frames)
    np.testing.assert_allclose(model.pair_distances(frames), expected, atol=1e-8)
    res = model.check(frames)
    assert res.min_distance == pytest.approx(expected.min(), abs=1e-8)
    assert expected[model.pair_names.index(res.closest_pair)] == pytest.approx(expected.min(), abs=1e-8)


def test_one_collision_model_checked_from_two_threads_gives_the_sequential_answers(robot, model):
    """The model moves FCL objects to each configuration: its lock must keep concurrent checks
    (the planner's worker and an obstacle recheck, say) from reading each other's transforms."""
    import threading

    rng = np.random.default_rng(7)
    qs = rng.uniform(-1.2, 1.2, (60, robot.n_joints))
    frames = link_frames(robot, qs)
    expected = [model.check(f).min_distance for f in frames]
    got: dict[int, list[float]] = {0: [], 1: []}

    def run(k: int) -> None:
        got[k] = [model.check(f).min_distance for f in frames]

    threads = [threading.Thread(target=run, args=(k,)) for k in (0, 1)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert got[0] == expected and got[1] == expected


# ---- ground ------------------------------------------------------------------------------------


def _lowest_corners(robot, frames):
    """Independent: every box corner as a homogeneous point through its link frame."""
    w, h = robot.section
    out = []
    for k in range(robot.n_links):
        corners = [
            frames[k] @ np.array([x, y, z, 1.0])
            for x in (0.0, robot.link_lengths[k])
            for y in (-w / 2, w / 2)
            for z in (-h / 2, h / 2)
        ]
        out.append(min(c[2] for c in corners))
    return np.array(out) - robot.ground_z


def test_flat_chain_touches_the_ground(robot):
    res = check_ground(robot, link_frames(robot, np.zeros(robot.n_joints)))
    np.testing.assert_allclose(res.link_clearance, 0.0, atol=1e-15)
    assert res.ok and res.base_min_clearance == pytest.approx(0.0, abs=1e-15)


def test_head_bent_down_goes_below_the_ground(robot):
    q = np.zeros(robot.n_joints)
    q[14] = -0.3  # joint_15 (pitch), negative: nose down
    res = check_ground(robot, link_frames(robot, q))
    lengths, h = robot.link_lengths, robot.section[1]
    expected = -(lengths[15] + lengths[16]) * math.sin(0.3) + 0.5 * h * (1 - math.cos(0.3))
    assert not res.ok
    assert res.upper_lowest_link == "link_17"
    assert res.upper_min_clearance == pytest.approx(expected, abs=1e-12)


def test_raised_link_clearance_and_corner_reference(robot, stable_q):
    q = np.zeros(robot.n_joints)
    q[8] = 0.5  # joint_9 lifts link_10 and beyond; link_10's lowest corner is at its tail end
    clearance = check_ground(robot, link_frames(robot, q)).link_clearance
    assert clearance[9] == pytest.approx(0.5 * robot.section[1] * (1 - math.cos(0.5)), abs=1e-15)
    for qq in (q, stable_q, np.linspace(-1.0, 1.0, robot.n_joints)):
        frames = link_frames(robot, qq)
        np.testing.assert_allclose(link_ground_clearance(robot, frames), _lowest_corners(robot, frames), atol=1e-14)


def test_ground_clearance_is_batched(robot, stable_q):
    qs = np.stack([stable_q, np.zeros(robot.n_joints)] * 3).reshape(3, 2, -1)
    out = ground_clearance(robot, qs)
    assert out.shape == (3, 2, robot.n_links)
    np.testing.assert_allclose(out[1, 0], _lowest_corners(robot, link_frames(robot, stable_q)), atol=1e-14)


# ---- joint limits ---------------------------------------------------------------------------


def test_limit_violation_numbers_and_no_clamping(robot, stable_q):
    q = stable_q.copy()
    q[11] = robot.upper_limits[11] + 0.031
    q[3] = robot.lower_limits[3] - 0.2
    lim = check_joint_limits(robot, q)
    assert lim.violating_joints == ("joint_4", "joint_12")
    assert lim.violation[11] == pytest.approx(0.031) and lim.violation[3] == pytest.approx(0.2)
    assert np.count_nonzero(lim.violation) == 2 and lim.max_violation == pytest.approx(0.2) and not lim.ok
    res = check_configuration(robot, q)
    np.testing.assert_array_equal(res.q, q)  # checked as given, not clamped
    assert "joint_12 exceeds its limit by 0.031 rad" in res.reasons
    assert "joint_4 exceeds its limit by 0.2 rad" in res.reasons
    assert not res.valid


def test_joint_at_its_limit_is_allowed(robot):
    q = np.zeros(robot.n_joints)
    q[0] = robot.upper_limits[0]
    assert check_joint_limits(robot, q).ok


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_joint_limit_tolerance_is_round_off_only(robot, stable_q, side):
    """Half the tolerance past a limit passes (round-off of a joint meant to sit on it), twice
    the tolerance fails."""
    limit = robot.upper_limits[12] if side > 0 else robot.lower_limits[12]
    qs = np.tile(stable_q, (2, 1))
    qs[0, 12] = limit + side * 0.5 * JOINT_LIMIT_TOL
    qs[1, 12] = limit + side * 2.0 * JOINT_LIMIT_TOL
    assert check_joint_limits(robot, qs[0]).ok
    beyond = check_joint_limits(robot, qs[1])
    assert not beyond.ok and beyond.violating_joints == ("joint_13",)


def test_the_sims_trajectory_gate_uses_the_planners_limit_tolerance(robot):
    """One tolerance: a position the planner accepts (within JOINT_LIMIT_TOL) the sim's gate
    accepts, one twice as far out it refuses."""
    from snake_head_planner.motion.reference import validate_points

    limits = (robot.lower_limits, robot.upper_limits)
    names = robot.joint_names
    for factor, ok in ((0.5, True), (2.0, False)):
        q = np.zeros((1, robot.n_joints))
        q[0, 3] = robot.upper_limits[3] + factor * JOINT_LIMIT_TOL
        assert check_joint_limits(robot, q[0]).ok is ok
        if ok:
            validate_points(names, names, np.array([1.0]), q, None, None, limits=limits)
        else:
            with pytest.raises(ValueError, match="outside the joint limits"):
                validate_points(names, names, np.array([1.0]), q, None, None, limits=limits)


# ---- check_configuration -----------------------------------------------------------------------


def test_valid_configuration(robot, stable_q):
    res = check_configuration(robot, stable_q)
    assert isinstance(res, ConfigurationValidity)
    assert res.valid and res.reasons == ()
    assert res.joint_limits.ok and not res.self_collision.self_collision
    assert res.ground.ok and res.stability.stable and res.stability.margin > 0.02


def test_straight_chain_com_and_refusal(robot):
    res = check_configuration(robot, np.zeros(robot.n_joints))
    ends = np.concatenate(([0.0], np.cumsum(robot.link_lengths)))
    s_mid = 0.5 * (ends[:-1] + ends[1:])
    mean_s = float(np.dot(robot.link_masses, s_mid) / robot.link_masses.sum())
    direction = np.array([math.cos(robot.tail_heading), math.sin(robot.tail_heading), 0.0])
    np.testing.assert_allclose(res.stability.com, robot.tail_position + mean_s * direction, atol=1e-15)
    # lying flat the whole chain is the (segment) support: the CoM is on it, margin 0, not stable
    assert res.stability.margin == pytest.approx(0.0, abs=1e-12) and not res.stability.stable
    # the upper part lifted (joint_9) and turned aside (joint_10): the support ends at joint_9
    # and the CoM lies off that segment; its distance to the segment, by hand, is the margin
    q = np.zeros(robot.n_joints)
    q[8], q[9] = 0.05, 0.8
    res = check_configuration(robot, q)
    pts = chain_points(robot, q)
    centres = 0.5 * (pts[:-1] + pts[1:])
    com = (robot.link_masses[:, None] * centres).sum(axis=0) / robot.total_mass
    a, b = pts[0, :2], pts[9, :2]
    u = np.clip((com[:2] - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
    outside = float(np.linalg.norm(com[:2] - (a + u * (b - a))))
    assert outside > 0.01 and pts[10, 2] > 0.001
    assert res.stability.margin == pytest.approx(-outside, abs=1e-12)
    assert res.reasons == (f"centre of mass {outside:.3g} m outside the support polygon",)


def test_reasons_name_each_failure(robot):
    q = np.zeros(robot.n_joints)
    q[1] = math.pi  # out of limits and folded onto link_1
    q[14] = -0.3  # head into the ground
    res = check_configuration(robot, q)
    assert not res.valid
    text = " | ".join(res.reasons)
    assert "joint_2 exceeds its limit by" in text
    assert "self-collision link_1/link_4 (-0.0405 m)" in res.reasons
    assert "upper part below the ground by" in text and "at link_17" in text
    assert "outside the support polygon" in text


def test_check_configuration_rejects_bad_input(robot):
    with pytest.raises(ValueError, match="16 joint angles"):
        check_configuration(robot, np.zeros(15))
    with pytest.raises(ValueError, match="finite"):
        check_configuration(robot, np.full(robot.n_joints, np.nan))


def test_core_imports_without_ros_or_pybullet():
    code = (
        "import sys\n"
        "for name in ('rclpy', 'pybullet'):\n"
        "    sys.modules[name] = None\n"
        "import snake_head_planner.judge.stability, snake_head_planner.judge.validity\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_link_centres_are_box_centres(robot, stable_q):
    # The FCL boxes sit at the link centres; their mid-point is the mean of the 8 corners.
    frames = link_frames(robot, stable_q)
    w, h = robot.section
    for k in (0, 8, 16):
        corners = [
            (frames[k] @ np.array([x, y, z, 1.0]))[:3]
            for x in (0.0, robot.link_lengths[k])
            for y in (-w / 2, w / 2)
            for z in (-h / 2, h / 2)
        ]
        np.testing.assert_allclose(np.mean(corners, axis=0), link_centres(robot, frames)[k], atol=1e-15)


def test_a_motion_sweep_gives_every_samples_verdict_and_the_exact_smallest_distance(robot):
    # SelfCollisionModel.sweep (the dense check's self-collision): FCL at a few samples only, yet
    # the same minimum as min_distances of every sample, and each sample's own free/colliding
    rng = np.random.default_rng(5)
    model = SelfCollisionModel(robot)
    rest = rest_joint_positions(robot)
    colliding = 0
    for k in range(12):
        a, b = rest.copy(), rest.copy()
        a[7:] = rng.uniform(-1.0, 1.0, 9) * robot.upper_limits[7:] * 0.5
        b[7:] = rng.uniform(-1.0, 1.0, 9) * robot.upper_limits[7:] * (0.3 + 0.7 * (k % 2))  # some curl into themselves
        frames = link_frames(robot, a + np.linspace(0.0, 1.0, 150)[:, None] * (b - a))
        every = model.min_distances(frames)
        free, smallest = model.sweep(frames)
        assert smallest == every.min()
        np.testing.assert_array_equal(free, every >= -CONTACT_TOL)
        colliding += int((~free).any())
    assert 0 < colliding < 12  # motions that pass and motions that collide
