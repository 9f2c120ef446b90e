"""The piecewise backbone (Eqs. 6-16) against computations written out in the test."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st
from scipy.integrate import quad

from snake_head_planner.curves import bezier, frenet as geometry
from snake_head_planner.curves.backbone import base_arc, build_backbone, solve_end_control_point
from snake_head_planner.model.reasons import Refusal
from snake_head_planner.model.robot import load_robot


def quartic(ctrl, t):
    """Eq. (4) written out."""
    p0, p1, p2, p3, p4 = ctrl
    u = 1.0 - t
    return p0 * u**4 + 4 * p1 * t * u**3 + 6 * p2 * t**2 * u**2 + 4 * p3 * t**3 * u + p4 * t**4


def quartic_d1(ctrl, t):
    p0, p1, p2, p3, p4 = ctrl
    u = 1.0 - t
    return 4 * ((p1 - p0) * u**3 + 3 * (p2 - p1) * t * u**2 + 3 * (p3 - p2) * t**2 * u + (p4 - p3) * t**3)


def arc_point(arc, t):
    """C_a(t) of the base arc from its centre, radius and start point (independent of BaseArc)."""
    start = arc.start - arc.centre
    a0 = math.atan2(start[1], start[0])
    a = a0 + arc.turn_sign * t
    return arc.centre + arc.radius * np.array([math.cos(a), math.sin(a), 0.0])


def test_base_arc_eqs_6_7(robot, arc):
    assert arc.central_angle == pytest.approx(math.pi)
    assert arc.radius == pytest.approx(0.646 / math.pi)
    np.testing.assert_allclose(arc.start, [0.0, -0.0405, 0.0], atol=1e-12)
    # length by quadrature of the finite-difference speed
    length, _ = quad(lambda t: np.linalg.norm((arc_point(arc, t + 1e-6) - arc_point(arc, t - 1e-6)) / 2e-6), 0, math.pi)
    assert length == pytest.approx(robot.base_length, abs=1e-6)
    # link 1 lies along the arc tangent at s_1: heading +y there; start heading ≈ 78.7 deg
    s1 = robot.link_lengths[0]
    tan_s1 = arc.tangent_at_arclength(np.array([s1]))[0]
    np.testing.assert_allclose(tan_s1, [0.0, 1.0, 0.0], atol=1e-12)
    tan0 = arc.tangent_at_arclength(np.array([0.0]))[0]
    assert math.degrees(math.atan2(tan0[1], tan0[0])) == pytest.approx(78.7, abs=0.05)
    assert np.cross(tan0, tan_s1)[2] > 0  # turns left


def test_c0_c1_c2_at_p0_as_vectors(backbone, arc):
    ctrl = backbone.control_points
    h = 1e-4
    theta = arc.central_angle
    # arc derivatives w.r.t. the paper's parameter t by central differences
    a1 = (arc_point(arc, theta + h) - arc_point(arc, theta - h)) / (2 * h)
    a2 = (arc_point(arc, theta + h) - 2 * arc_point(arc, theta) + arc_point(arc, theta - h)) / h**2
    # Bézier derivatives at 0 by one-sided differences of Eq. (4) written out
    b0 = quartic(ctrl, 0.0)
    b1 = (-3 * quartic(ctrl, 0.0) + 4 * quartic(ctrl, h) - quartic(ctrl, 2 * h)) / (2 * h)
    b2 = (2 * quartic(ctrl, 0.0) - 5 * quartic(ctrl, h) + 4 * quartic(ctrl, 2 * h) - quartic(ctrl, 3 * h)) / h**2
    np.testing.assert_allclose(b0, arc_point(arc, theta), atol=1e-12)
    np.testing.assert_allclose(b1, a1, atol=1e-6)
    np.testing.assert_allclose(b2, a2, atol=2e-4)


def test_phase_jump_is_zero_at_c2_join(backbone, arc):
    theta = np.array([arc.central_angle])
    t_a, _, b_a = geometry.frenet_frame(arc.first_derivative(theta), arc.second_derivative(theta))
    d = bezier.derivatives(backbone.control_points, np.array([0.0]), order=2)
    _, _, b_b = geometry.frenet_frame(d[1], d[2])
    assert abs(float(geometry.phase_jump(t_a, b_a, b_b)[0])) < 1e-9


def test_phase_jump_of_a_c1_only_join_is_not_zero(arc):
    """A C¹ join with P2 lifted out of the arc plane has a phase jump (Fig. 5a)."""
    theta = np.array([arc.central_angle])
    t_a, _, b_a = geometry.frenet_frame(arc.first_derivative(theta), arc.second_derivative(theta))
    p0 = arc.end
    p1 = p0 + arc.first_derivative(theta)[0] / 2
    p2 = p1 + np.array([0.0, 0.0, 0.1])
    d = bezier.derivatives(np.stack((p0, p1, p2)), np.array([0.0]), order=2)
    _, _, b_b = geometry.frenet_frame(d[1], d[2])
    assert abs(float(geometry.phase_jump(t_a, b_a, b_b)[0])) > 0.5


def test_upper_arc_length_and_end_tangent(backbone, robot):
    ctrl = backbone.control_points
    length, _ = quad(lambda t: np.linalg.norm(quartic_d1(ctrl, t)), 0, 1, epsabs=1e-12, epsrel=1e-12, limit=200)
    assert length == pytest.approx(robot.upper_length, abs=1e-6)
    end = quartic_d1(ctrl, 1.0)
    unit = end / np.linalg.norm(end)
    np.testing.assert_allclose(np.cross(unit, backbone.tangent), 0.0, atol=1e-12)  # Eq. (16)
    assert unit @ backbone.tangent > 0.999999
    np.testing.assert_allclose(quartic(ctrl, 1.0), backbone.goal, atol=1e-12)
    assert backbone.length == pytest.approx(robot.total_length, abs=1e-9)  # Eq. (15)


def test_predefined_k_picks_the_nearest_root():
    """Where several λ roots exist (a contrived control polygon), the one nearest k wins."""
    fixed = np.array([[0.0, 0.0, 0.0], [-0.27, 0.21, 0.23], [-0.09, -0.21, 0.25]])
    goal = np.array([0.35, -0.16, -0.31])
    tangent = np.array([-5.0, 1.0, 8.0]) / math.sqrt(90.0)
    first = solve_end_control_point(fixed, goal, tangent, 0.9, k=0.01)
    assert len(first.roots) >= 2
    for root in first.roots:
        chosen = solve_end_control_point(fixed, goal, tangent, 0.9, k=root + 1e-4)
        assert chosen.lam == pytest.approx(root, abs=1e-12)
        assert float(bezier.arc_length(chosen.control_points)) == pytest.approx(0.9, abs=1e-9)


@pytest.mark.parametrize(
    "position, tangent, code",
    [
        ([math.nan, 0, 0.2], [1, 0, 0], "bad_input"),
        ([0, math.inf, 0.2], [1, 0, 0], "bad_input"),
        ([-0.3, -0.2, 0.3], [0, 0, 0], "bad_input"),
        ([-0.3, -0.2, 0.3], [math.nan, 0, 1], "bad_input"),
        ([1.5, 0.0, 0.3], [1, 0, 0], "unreachable"),
        ([-0.3, -0.2, -0.05], [1, 0, 0], "below_ground"),
        ([-0.3, -0.2], [1, 0, 0], "bad_input"),
    ],
)
def test_bad_goals_raise_planning_error(robot, position, tangent, code):
    with pytest.raises(Refusal) as info:
        build_backbone(robot, position, tangent)
    assert info.value.code == code
    assert str(info.value)


def test_a_huge_goal_is_unreachable_with_its_distance_in_words(robot):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflow on the way
        with pytest.raises(Refusal) as info:
            build_backbone(robot, [1e308, 0.0, 0.3], [1, 0, 0])
    assert info.value.code == "unreachable"
    assert "goal is 1e+308 m from" in str(info.value)


def test_goal_near_full_reach_off_the_start_tangent_has_no_root(robot):
    """0.72 m straight up from P0 (upper part 0.738 m): the C² start bends the curve along the
    base tangent first, so even P3 = P4 gives a curve longer than the upper part."""
    arc = base_arc(robot)
    t0 = arc.tangent_at_arclength(np.array([arc.length]))[0]
    up = math.cos(1.5) * t0 + math.sin(1.5) * np.array([0.0, 0.0, 1.0])
    with pytest.raises(Refusal) as info:
        build_backbone(robot, arc.end + 0.72 * up, up)
    assert info.value.code == "no_root"
    assert "at least" in str(info.value)


@settings(max_examples=60, deadline=None)
@given(
    st.floats(0.1, 0.68), st.floats(0.0, 2 * math.pi), st.floats(0.05, math.pi / 2),
    st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1),
)
def test_random_reachable_goals(rho, azimuth, elevation, tx, ty, tz):
    robot = load_robot()
    arc = base_arc(robot)
    goal = arc.end + rho * np.array([math.cos(azimuth) * math.cos(elevation),
                                     math.sin(azimuth) * math.cos(elevation), math.sin(elevation)])
    tangent = np.array([tx, ty, tz])
    assume(np.linalg.norm(tangent) > 0.1)
    try:
        bb = build_backbone(robot, goal, tangent)
    except Refusal as exc:
        assume(exc.code != "no_root")
        raise
    ctrl = bb.control_points
    length, _ = quad(lambda t: np.linalg.norm(quartic_d1(ctrl, t)), 0, 1, epsabs=1e-11, epsrel=1e-11, limit=400)
    assert length == pytest.approx(robot.upper_length, abs=1e-6)
    end = quartic_d1(ctrl, 1.0)
    assert end @ bb.tangent / np.linalg.norm(end) > 1 - 1e-12
    np.testing.assert_allclose(ctrl[:3], build_backbone(robot, arc.end + [0, 0, 0.3], [0, 0, 1]).control_points[:3])


def test_degree_elevation_is_the_same_curve(backbone):
    ctrl = backbone.control_points
    t = np.linspace(0, 1, 101)
    for times in (1, 2, 3):
        g = bezier.elevate(ctrl, times)
        assert g.shape == (5 + times, 3)
        for a, b in zip(bezier.derivatives(ctrl, t, 3), bezier.derivatives(g, t, 3)):
            np.testing.assert_allclose(a, b, atol=1e-10)
        assert float(bezier.arc_length(g)) == pytest.approx(float(bezier.arc_length(ctrl)), abs=1e-12)
    # Eq. (47) by hand for one step
    h = 4
    g = bezier.elevate(ctrl)
    np.testing.assert_allclose(g[2], 2 / 5 * ctrl[1] + 3 / 5 * ctrl[2])
    np.testing.assert_allclose(g[[0, -1]], ctrl[[0, -1]])
    assert h + 1 == g.shape[0] - 1


def test_arclength_inversion(backbone):
    ctrl = backbone.control_points
    s = np.linspace(0, backbone.upper.length, 37)
    t = bezier.parameters_at_arclength(ctrl, s)
    for si, ti in zip(s[1:], t[1:]):
        direct, _ = quad(lambda u: np.linalg.norm(quartic_d1(ctrl, u)), 0, ti, epsabs=1e-13, limit=200)
        assert direct == pytest.approx(si, abs=1e-9)
    with pytest.raises(ValueError, match="outside"):
        bezier.parameters_at_arclength(ctrl, np.array([backbone.upper.length + 0.01]))


def test_huge_tangent_is_just_a_direction(robot):
    small = build_backbone(robot, [-0.2, 0.05, 0.4], [1.0, 1.0, 0.0])
    huge = build_backbone(robot, [-0.2, 0.05, 0.4], [1e308, 1e308, 0.0])
    np.testing.assert_allclose(huge.tangent, small.tangent, atol=1e-15)
    with pytest.raises(Refusal, match="zero length"):
        build_backbone(robot, [-0.2, 0.05, 0.4], [1e-12, 0.0, 0.0])


@pytest.mark.skipif(__import__("snake_head_planner.curves.backbone", fromlist=["_backbone_kernel"])._backbone_kernel()
                    is None, reason="numba cannot build the arc-length root kernel here")
def test_the_compiled_root_is_the_numpy_and_brentq_twins_root(robot, arc):
    """1,200 seeded goals (as bench/plan_latency.py draws them, out of reach ones among them):
    the compiled grid and Brent refinement refuse the same goals with the same reason, and find
    the same roots as bezier.arc_length's numpy twin with scipy's brentq."""
    from snake_head_planner.curves.backbone import continuity_control_points

    fixed = continuity_control_points(arc, degree=4)
    rng = np.random.default_rng(41)
    rho = rng.uniform(0.15, 0.75, 1200)
    az, el = rng.uniform(0, 2 * np.pi, 1200), rng.uniform(0.05, np.pi / 2, 1200)
    goals = arc.end + rho[:, None] * np.stack((np.cos(az) * np.cos(el), np.sin(az) * np.cos(el), np.sin(el)), axis=1)
    tangents = rng.normal(size=(1200, 3))
    tangents /= np.linalg.norm(tangents, axis=1, keepdims=True)
    solved = refused = 0
    k = robot.upper_length / 4.0
    for goal, tangent in zip(goals, tangents):
        got = want = None
        try:
            got = solve_end_control_point(fixed, goal, tangent, robot.upper_length, k)
        except Refusal as exc:
            got = exc.code
        try:
            want = solve_end_control_point(fixed, goal, tangent, robot.upper_length, k, compiled=False)
        except Refusal as exc:
            want = exc.code
        if not hasattr(want, "lam"):
            assert got == want
            refused += 1
            continue
        # the roots are kept rounded to 1e-12 m: a last-bit difference can round one step apart
        np.testing.assert_allclose(got.roots, want.roots, rtol=0, atol=1.5e-12)
        assert got.lam == pytest.approx(want.lam, abs=1.5e-12)
        assert got.length == pytest.approx(robot.upper_length, abs=1e-10)
        solved += 1
    assert solved >= 1000 and refused >= 20
