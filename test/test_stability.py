"""Support polygon, centre of mass, signed margins and ZMP (paper Section 2.4, Eqs. 25-42).

Every expected value is computed independently in the test: by hand, in closed form for
motions with a known answer, or by a plain loop over edges.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from snake_head_planner.judge.stability import (
    StaticStability,
    centre_of_mass,
    signed_margin,
    static_margins,
    static_stability,
    support_polygon,
)
from snake_head_planner.judge.zmp import GRAVITY, angular_velocities, momenta, zmp_from_link_states, zmp_of_motion
from snake_head_planner.model.kinematics import chain_points, link_centres, link_frames
from snake_head_planner.model.robot import load_robot


@pytest.fixture(scope="module")
def robot():
    return load_robot()


@pytest.fixture(scope="module")
def raised_q(robot):
    """A coiled base (yaw joints 2, 4, 6 at 0.8 rad) with the head raised by joints 9 and 11."""
    q = np.zeros(robot.n_joints)
    q[[1, 3, 5]] = 0.8
    q[8], q[10], q[12] = 0.5, 0.4, -0.3
    q[9] = 0.2
    return q


def _rot_x(theta):
    c, s = np.cos(theta), np.sin(theta)
    out = np.zeros(np.shape(theta) + (3, 3))
    out[..., 0, 0] = 1.0
    out[..., 1, 1], out[..., 1, 2] = c, -s
    out[..., 2, 1], out[..., 2, 2] = s, c
    return out


def _rot_z(theta):
    c, s = np.cos(theta), np.sin(theta)
    out = np.zeros(np.shape(theta) + (3, 3))
    out[..., 2, 2] = 1.0
    out[..., 0, 0], out[..., 0, 1] = c, -s
    out[..., 1, 0], out[..., 1, 1] = s, c
    return out


# ---- support polygon and margins ------------------------------------------------------------

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])  # CCW unit square


def test_square_margin_inside_is_distance_to_nearest_edge():
    pts = np.array([[0.5, 0.5], [0.1, 0.3], [0.8, 0.95], [0.25, 0.02]])
    expected = np.array([0.5, 0.1, 0.05, 0.02])
    np.testing.assert_allclose(signed_margin(SQUARE, pts), expected, atol=1e-15)


def test_square_margin_outside_is_minus_distance_to_polygon():
    pts = np.array([[1.5, 0.5], [0.5, -0.2], [2.0, 2.0], [-0.3, -0.4], [-0.1, 0.7]])
    expected = -np.array([0.5, 0.2, math.sqrt(2.0), 0.5, 0.1])
    np.testing.assert_allclose(signed_margin(SQUARE, pts), expected, atol=1e-15)


def test_margin_is_zero_on_the_boundary_and_keeps_batch_shape():
    pts = np.array([[[0.0, 0.5], [1.0, 1.0]], [[0.3, 1.0], [0.5, 0.5]]])
    m = signed_margin(SQUARE, pts)
    assert m.shape == (2, 2)
    np.testing.assert_allclose(m, [[0.0, 0.0], [0.0, 0.5]], atol=1e-15)


def test_margin_rejects_clockwise_and_bad_shapes():
    with pytest.raises(ValueError, match="counter-clockwise"):
        signed_margin(SQUARE[::-1], np.zeros(2))
    with pytest.raises(ValueError, match="points"):
        signed_margin(SQUARE, np.zeros(3))
    with pytest.raises(ValueError, match="polygon"):
        signed_margin(np.zeros((0, 2)), np.zeros(2))


def test_margin_to_a_segment_is_minus_the_distance():
    seg = np.array([[0.0, 0.0], [0.0, 2.0]])
    np.testing.assert_allclose(signed_margin(seg, np.array([[0.0, 1.0], [0.5, 1.0], [0.0, 3.0]])), [0.0, -0.5, -1.0])


def _reference_margin(poly, p):
    """Plain-loop signed distance: min over edges, sign from the half-planes."""
    best, inside = np.inf, True
    k = len(poly)
    for i in range(k):
        a, b = poly[i], poly[(i + 1) % k]
        e = b - a
        u = min(max(float(np.dot(p - a, e) / np.dot(e, e)), 0.0), 1.0)
        best = min(best, float(np.linalg.norm(p - (a + u * e))))
        if e[0] * (p[1] - a[1]) - e[1] * (p[0] - a[0]) <= 0.0:
            inside = False
    return best if inside else -best


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_margin_matches_a_plain_loop_on_random_hulls(seed):
    from scipy.spatial import ConvexHull

    rng = np.random.default_rng(seed)
    cloud = rng.normal(size=(12, 2))
    poly = cloud[ConvexHull(cloud).vertices]
    pts = rng.normal(scale=1.5, size=(20, 2))
    expected = np.array([_reference_margin(poly, p) for p in pts])
    np.testing.assert_allclose(signed_margin(poly, pts), expected, atol=1e-12)


def test_support_polygon_is_the_ccw_hull_of_tail_and_base_joints(robot):
    nb = robot.n_base_links
    pts = np.zeros((robot.n_links + 1, 3))
    base = np.array([[0, 0], [0.4, 0], [0.2, 0.1], [0.4, 0.3], [0.1, 0.2], [0, 0.3], [0.2, 0.2], [0.3, 0.1],
                     [0.05, 0.05]])
    assert base.shape[0] == nb + 1
    pts[: nb + 1, :2] = base
    pts[nb + 1 :, :2] = [5.0, 5.0]  # the upper part must not enter the polygon
    pts[nb + 1 :, 2] = 0.3
    poly = support_polygon(robot, pts)
    corners = {(0.0, 0.0), (0.4, 0.0), (0.4, 0.3), (0.0, 0.3)}
    assert {tuple(map(float, v)) for v in poly} == corners
    x, y = poly[:, 0], poly[:, 1]
    area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    assert area == pytest.approx(0.12)  # positive: counter-clockwise


def test_support_polygon_from_frames_equals_from_points(robot, raised_q):
    frames = link_frames(robot, raised_q)
    np.testing.assert_allclose(support_polygon(robot, frames), support_polygon(robot, chain_points(robot, raised_q)))


def test_support_polygon_rejects_wrong_shapes(robot):
    with pytest.raises(ValueError, match="expected link frames"):
        support_polygon(robot, np.zeros((9, 2)))


def test_straight_chain_has_a_segment_polygon(robot):
    """Lying flat, the whole chain rests on the ground; with the upper part raised at joint_9
    only the tail .. joint_9 points do (Eq. 25's base joints and joint_9 still on the ground)."""
    tail_y = float(robot.tail_position[1])
    poly = support_polygon(robot, link_frames(robot, np.zeros(robot.n_joints)))
    assert poly.shape == (2, 2)
    assert sorted(float(v) for v in poly[:, 1]) == pytest.approx([tail_y, tail_y + robot.total_length])
    q = np.zeros(robot.n_joints)
    q[8] = 1.0  # joint_9 pitches the upper part up
    poly = support_polygon(robot, link_frames(robot, q))
    s9 = float(robot.joint_arclengths[9])
    assert sorted(float(v) for v in poly[:, 1]) == pytest.approx([tail_y, tail_y + s9])


# ---- centre of mass and static stability ----------------------------------------------------


def test_com_of_straight_chain_is_the_hand_weighted_mean(robot):
    frames = link_frames(robot, np.zeros(robot.n_joints))
    # Straight chain along the tail heading (+y) from the tail tip; link i's centre at its mid.
    s_mid = [sum(robot.link_lengths[:i]) + 0.5 * robot.link_lengths[i] for i in range(robot.n_links)]
    mean_s = sum(m * s for m, s in zip(robot.link_masses, s_mid)) / sum(robot.link_masses)
    heading = np.array([math.cos(robot.tail_heading), math.sin(robot.tail_heading), 0.0])
    np.testing.assert_allclose(centre_of_mass(robot, frames), robot.tail_position + mean_s * heading, atol=1e-15)


def test_com_is_batched(robot, raised_q):
    qs = np.stack([raised_q, np.zeros(robot.n_joints), -raised_q]).reshape(3, 1, -1)
    com = centre_of_mass(robot, link_frames(robot, qs))
    assert com.shape == (3, 1, 3)
    for k in range(3):
        centres = link_centres(robot, link_frames(robot, qs[k, 0]))
        np.testing.assert_allclose(com[k, 0], np.average(centres, axis=0, weights=robot.link_masses))


def test_static_stability_fields(robot, raised_q):
    res = static_stability(robot, raised_q)
    assert isinstance(res, StaticStability)
    np.testing.assert_allclose(res.com_xy, res.com[:2])
    assert res.margin == pytest.approx(_reference_margin(res.polygon, res.com_xy))
    assert res.stable == (res.margin > 0)
    with pytest.raises(AttributeError):
        res.margin = 1.0  # frozen


def test_head_raised_over_a_curled_base_is_statically_stable(robot):
    # Base yaw joints 2, 4, 6 at 60 deg: a half loop; joint 8 turns the upper part back over it
    # and joints 9, 11 lift it, so the CoM falls inside the base polygon.
    q = np.zeros(robot.n_joints)
    q[[1, 3, 5]] = math.pi / 3
    q[7], q[8], q[10] = 1.5, 1.5, -0.75
    res = static_stability(robot, q)
    assert res.stable and res.margin > 0.02
    assert res.margin == pytest.approx(_reference_margin(res.polygon, res.com[:2]))
    # Straightening the base joints moves the polygon away from the CoM.
    q[[1, 3, 5]] = 0.0
    assert not static_stability(robot, q).stable


def test_static_margins_batched_match_single(robot, raised_q):
    q2 = raised_q.copy()
    q2[2] = 0.3  # another base shape
    qs = np.stack([raised_q, q2, raised_q, np.zeros(robot.n_joints)])
    com, margins = static_margins(robot, qs)
    assert com.shape == (4, 3) and margins.shape == (4,)
    for k in range(4):
        res = static_stability(robot, qs[k])
        assert margins[k] == pytest.approx(res.margin, abs=1e-12)
        np.testing.assert_allclose(com[k], res.com)


# ---- ZMP ------------------------------------------------------------------------------------


def test_static_pose_zmp_is_com_projection(robot, raised_q):
    times = np.array([0.0, 0.001, 0.0025, 0.004, 0.0071])  # non-uniform
    zmp = zmp_of_motion(robot, np.tile(raised_q, (times.size, 1)), times)
    com = centre_of_mass(robot, link_frames(robot, raised_q))
    np.testing.assert_allclose(zmp, np.tile(com[:2], (times.size, 1)), atol=1e-9)


@pytest.mark.parametrize("p_z", [0.0, -0.0215])
def test_uniformly_accelerated_robot(robot, raised_q, p_z):
    """Whole robot translating rigidly with acceleration a: ZMP = c_xy - (c_z - p_z) a_xy / g."""
    a = np.array([1.7, -0.6])
    rng = np.random.default_rng(3)
    times = np.cumsum(rng.uniform(0.5e-3, 2e-3, size=40))  # non-uniform steps
    base = np.tile(robot.tail_frame, (times.size, 1, 1))
    base[:, :2, 3] += 0.5 * a * times[:, None] ** 2 + np.array([0.2, -0.1]) * times[:, None]
    zmp = zmp_of_motion(robot, np.tile(raised_q, (times.size, 1)), times, base_frames=base, p_z=p_z)
    com = centre_of_mass(robot, link_frames(robot, np.tile(raised_q, (times.size, 1)), base))
    expected = com[:, :2] - (com[:, 2:3] - p_z) * a / GRAVITY
    np.testing.assert_allclose(zmp, expected, atol=1e-9)


def test_uniformly_accelerated_single_body_with_vertical_acceleration():
    """Eqs. (41)-(42) with dP_z/dt: dL/dt = M c x a, so p_x = x - z a_x / (g + a_z) for p_z = 0."""
    a = np.array([0.8, 0.3, 2.0])
    times = np.linspace(0.0, 0.05, 11)
    c0 = np.array([0.1, -0.2, 0.3])
    com = (c0 + 0.5 * a * times[:, None] ** 2)[:, None, :]
    rot = np.tile(np.eye(3), (times.size, 1, 1, 1))
    zmp = zmp_from_link_states(np.array([2.0]), np.eye(3)[None] * 0.01, com, rot, times)
    g = GRAVITY
    expected = com[:, 0, :2] - com[:, 0, 2:3] * a[:2] / (g + a[2])
    np.testing.assert_allclose(zmp, expected, atol=1e-9)


def test_body_spinning_up_in_place():
    """A body with full inertia turning about world x through its fixed centre, theta = alpha t^2 / 2.

    omega = alpha t e_x, L = R I R^T omega = alpha t R I e_x, so
    dL/dt = alpha R I e_x + alpha^2 t^2 e_x x (R I e_x), P = 0, and p = c_xy + (-dL_y, dL_x) / (M g).
    """
    mass, alpha = 1.5, 3.0
    inertia = np.array([[0.02, 0.003, -0.004], [0.003, 0.03, 0.002], [-0.004, 0.002, 0.025]])
    c0 = np.array([0.2, 0.1, 0.15])
    times = np.arange(0.0, 0.5, 1e-3)
    rot = _rot_x(0.5 * alpha * times**2)
    com = np.tile(c0, (times.size, 1, 1))
    zmp = zmp_from_link_states(np.array([mass]), inertia[None], com, rot[:, None], times)
    i_ex = np.einsum("tab,b->ta", rot, inertia[:, 0])
    l_dot = alpha * i_ex + (alpha * times[:, None]) ** 2 * np.cross(np.array([1.0, 0.0, 0.0]), i_ex)
    mg = mass * GRAVITY
    expected = np.stack([c0[0] - l_dot[:, 1] / mg, c0[1] + l_dot[:, 0] / mg], axis=1)
    # Interior samples are second-order accurate; the rates at the two ends come from
    # one-sided differences of one-sided velocities and are only first-order.
    np.testing.assert_allclose(zmp[2:-2], expected[2:-2], atol=1e-7)
    np.testing.assert_allclose(zmp, expected, atol=1e-5)
    # The centre-line answer for a principal axis, |p_y - y| = I_xx alpha / (M g), at t = 0.
    assert zmp[0, 1] - c0[1] == pytest.approx(inertia[0, 0] * alpha / mg, rel=1e-4)


def test_angular_velocity_of_a_steady_spin():
    times = np.linspace(0.0, 1.0, 1001)
    rot = _rot_z(2.5 * times)[:, None]
    omega = angular_velocities(rot, times)
    # Central differences of sin/cos: relative error (w h)^2 / 6 inside, twice that at the ends.
    np.testing.assert_allclose(omega[:, 0], np.tile([0.0, 0.0, 2.5], (times.size, 1)), atol=1e-5)


def test_robot_rigidly_turning_about_vertical_axis(robot, raised_q):
    """Rigid rotation at constant rate w about world z: dP/dt = w x P, dL/dt = w x L."""
    rate = 1.3
    times = np.arange(0.0, 0.3, 1e-3)
    base = np.tile(robot.tail_frame, (times.size, 1, 1))
    spin = _rot_z(rate * times)
    base[:, :3, :3] = spin @ robot.tail_rotation
    base[:, :3, 3] = np.einsum("tab,b->ta", spin, robot.tail_position)
    qs = np.tile(raised_q, (times.size, 1))
    zmp = zmp_of_motion(robot, qs, times, base_frames=base, p_z=0.0)

    frames = link_frames(robot, qs, base)
    c, rot = link_centres(robot, frames), frames[..., :3, :3]
    w = np.array([0.0, 0.0, rate])
    m = robot.link_masses
    v = np.cross(w, c)
    p_tot = (m[:, None] * v).sum(axis=1)
    l_tot = (np.cross(c, m[:, None] * v) + np.einsum("tjab,jbc,tjdc,d->tja", rot, robot.link_inertias, rot, w)).sum(1)
    p_dot, l_dot = np.cross(w, p_tot), np.cross(w, l_tot)
    com = np.einsum("tjk,j->tk", c, m) / m.sum()
    mg = m.sum() * GRAVITY
    expected = np.stack(
        [(mg * com[:, 0] - l_dot[:, 1]) / (mg + p_dot[:, 2]), (mg * com[:, 1] + l_dot[:, 0]) / (mg + p_dot[:, 2])], axis=1
    )
    np.testing.assert_allclose(zmp[2:-2], expected[2:-2], atol=1e-7)
    np.testing.assert_allclose(zmp, expected, atol=5e-5)  # first-order end samples
    # It differs from the CoM projection by the centrifugal term, so the test has teeth.
    assert np.abs(zmp - com[:, :2]).max() > 1e-3


def test_momenta_against_cross_products(robot):
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(0)
    n = robot.n_links
    c, v, w = rng.normal(size=(3, 4, n, 3))
    rot = Rotation.random(4 * n, random_state=1).as_matrix().reshape(4, n, 3, 3)
    p_tot, l_tot = momenta(robot.link_masses, robot.link_inertias, c, rot, v, w)
    m = robot.link_masses[:, None]
    np.testing.assert_allclose(p_tot, (m * v).sum(axis=1))
    spin = np.einsum("tjab,jbc,tjdc,tjd->tja", rot, robot.link_inertias, rot, w)
    np.testing.assert_allclose(l_tot, (np.cross(c, m * v) + spin).sum(axis=1), atol=1e-14)


def test_free_fall_has_no_zmp():
    times = np.linspace(0.0, 0.01, 5)
    com = np.stack([np.zeros_like(times), np.zeros_like(times), -0.5 * GRAVITY * times**2], axis=1)[:, None]
    rot = np.tile(np.eye(3), (times.size, 1, 1, 1))
    with pytest.raises(ValueError, match="free fall"):
        zmp_from_link_states(np.array([1.0]), np.eye(3)[None], com, rot, times)


def test_zmp_input_validation(robot, raised_q):
    qs = np.tile(raised_q, (3, 1))
    with pytest.raises(ValueError, match="increase strictly"):
        zmp_of_motion(robot, qs, np.array([0.0, 0.1, 0.1]))
    with pytest.raises(ValueError, match="times must have shape"):
        zmp_of_motion(robot, qs, np.array([0.0, 0.1]))
    with pytest.raises(ValueError, match="at least 2"):
        zmp_of_motion(robot, qs[:1], np.array([0.0]))
    with pytest.raises(ValueError, match="q must be"):
        zmp_of_motion(robot, raised_q, np.array([0.0]))


def test_the_one_2d_hull_has_qhull_s_vertices_in_counter_clockwise_order():
    """primitives.hull_indices (the sim's contact polygon, Eq. (25)'s support polygon, the fast
    judge) against scipy's Qhull on 3,000 seeded sets, a third with points on a 0.1 m grid
    (repeated and collinear points), and on the degenerate sets Qhull refuses."""
    from scipy.spatial import ConvexHull, QhullError

    from snake_head_planner.model.primitives import hull_indices

    rng = np.random.default_rng(3)
    compared = 0
    for k in range(3000):
        p = rng.normal(size=(int(rng.integers(3, 40)), 2))
        if k % 3 == 0:
            p = np.round(p, 1)
        try:
            want = ConvexHull(p).vertices
        except QhullError:  # a collinear grid set (a few of the smallest)
            continue
        compared += 1
        got = hull_indices(p)
        assert {tuple(v) for v in p[got].tolist()} == {tuple(v) for v in p[want].tolist()}
        assert len(got) == len({tuple(v) for v in p[got].tolist()})  # no vertex twice
        q = p[got]
        assert np.sum(q[:, 0] * np.roll(q[:, 1], -1) - np.roll(q[:, 0], -1) * q[:, 1]) > 0.0  # CCW
    assert compared > 2900
    line = np.array([[0.0, 0.0], [2.0, 2.0], [1.0, 1.0], [0.5, 0.5]])
    assert hull_indices(line) == [0, 1]  # a segment: its two ends
    assert hull_indices(np.ones((4, 2))) == [0]  # one point
    assert hull_indices(np.zeros((0, 2))) == []
