"""Obstacle avoidance (Sec. 4.1, Algorithm 1): elevation, distances against FCL, the avoidance
loop on single spheres with a known collision-free curve, failures, and the plan façade."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import fcl
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from snake_head_planner.avoidance.obstacle_model import AvoidanceOptions, qp_move
from snake_head_planner.curves import bezier
from snake_head_planner.curves.backbone import (
    Backbone,
    base_arc,
    continuity_control_points,
    solve_end_control_point,
)
from snake_head_planner.discretize.discretization import sample_backbone
from snake_head_planner.discretize.modified import discretize_modified
from snake_head_planner.judge.clearance import (
    Sphere,
    base_chain_points,
    chain_clearances,
    check_obstacles,
    link_clearances,
    segment_clearances,
    segment_distances,
    sphere_array,
    to_spheres,
)
from snake_head_planner.judge.validity import check_configuration
from snake_head_planner.model.kinematics import chain_points_from_frames
from snake_head_planner.model.reasons import Refusal
from snake_head_planner.model.tolerances import TOLERANCE_LENGTH
from snake_head_planner.motion.plan import PlanOptions, plan_head_pose, plan_to_dict

R = 0.0304  # m, the envelope radius of config/robot.yaml (checked below)


def test_envelope_radius_is_the_papers(robot):
    assert robot.envelope_radius == pytest.approx(R)


# ---- degree elevation as Algorithm 1 uses it ----------------------------------------------------


@pytest.mark.parametrize("times", [1, 2, 3])
def test_elevated_quartic_is_the_same_curve_and_keeps_the_c2_join(robot, arc, backbone, times):
    """Elevation (Eq. 47) changes nothing of the curve: points, derivatives to order 3 and the
    length agree to round-off, and the first three points are still those that C²-join the arc
    (Eqs. 11-12) for the new degree, so keeping G0..G2 keeps the join."""
    ctrl = backbone.control_points
    g = bezier.elevate(ctrl, times)
    assert g.shape == (5 + times, 3)
    t = np.linspace(0.0, 1.0, 41)
    for a, b in zip(bezier.derivatives(ctrl, t, 3), bezier.derivatives(g, t, 3)):
        np.testing.assert_allclose(b, a, atol=1e-12 * max(1.0, np.abs(a).max()))
    assert float(bezier.arc_length(g)) == pytest.approx(robot.upper_length, abs=1e-9)
    np.testing.assert_allclose(g[:3], continuity_control_points(arc, degree=4 + times), atol=1e-14)
    np.testing.assert_allclose(g[-1], backbone.goal, atol=0)


def test_resolving_the_end_point_of_the_elevated_curve_gives_it_back(robot, backbone):
    """With G0..G3 of the elevated quartic fixed, Eqs. 15-16 solved for G4 return the same curve
    (λ scales by h/(h+1): G4 = P4 − (4/5) λ r_a)."""
    g = bezier.elevate(backbone.control_points)
    upper = solve_end_control_point(g[:4], backbone.goal, backbone.tangent, robot.upper_length,
                                    0.8 * backbone.upper.lam)
    assert upper.lam == pytest.approx(0.8 * backbone.upper.lam, rel=1e-9)
    np.testing.assert_allclose(upper.control_points, g, atol=1e-10)


# ---- distances (Algorithm 1, lines 4-13) vs FCL -------------------------------------------------


def _fcl_distance(geometry, start, end, centre, radius, signed=False) -> float:
    """FCL distance between ``geometry`` (a z-axis capsule or cylinder of the segment's length,
    centred) placed on the segment and a sphere."""
    axis = (end - start) / np.linalg.norm(end - start)
    z = np.array([0.0, 0.0, 1.0])
    v, c = np.cross(z, axis), float(z @ axis)
    skew = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    rot = np.eye(3) + skew + skew @ skew / (1.0 + c) if c > -1.0 + 1e-12 else np.diag([1.0, -1.0, -1.0])
    link = fcl.CollisionObject(geometry, fcl.Transform(rot, 0.5 * (start + end)))
    ball = fcl.CollisionObject(fcl.Sphere(radius), fcl.Transform(np.asarray(centre, dtype=float)))
    return float(fcl.distance(link, ball, fcl.DistanceRequest(enable_signed_distance=signed), fcl.DistanceResult()))


def _random_segment_cases(seed: int, n: int):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        start = rng.uniform(-0.5, 0.5, 3)
        length = rng.uniform(0.04, 0.09)
        direction = rng.normal(size=3)
        end = start + length * direction / np.linalg.norm(direction)
        yield start, end, rng.uniform(0.01, 0.08)


def test_clearance_matches_fcl_capsule_sphere_distance():
    """ds + l_t is the FCL distance between the link's capsule (the swept sphere of Algorithm 1)
    and the sphere, wherever the closest point falls (inside the segment or at an end)."""
    rng = np.random.default_rng(7)
    checked = {"inside": 0, "end": 0}
    for start, end, radius in _random_segment_cases(1, 200):
        centre = start + rng.uniform(-0.25, 0.25, 3)
        c = segment_clearances(start[None], end[None], np.array([[*centre, radius]]), R)
        expected = _fcl_distance(fcl.Capsule(R, float(np.linalg.norm(end - start))), start, end, centre, radius)
        if expected <= 0.0:
            continue
        assert float(c.ds[0, 0]) + TOLERANCE_LENGTH == pytest.approx(expected, abs=1e-9)
        checked["inside" if 0.0 < c.t[0, 0] < 1.0 else "end"] += 1
    assert min(checked.values()) >= 20


def test_clearance_matches_fcl_cylinder_where_the_closest_point_is_inside_the_segment():
    """Where the sphere centre projects inside the segment the capsule and the flat-ended
    cylinder of the paper's envelope have the same distance to the sphere: FCL's cylinder."""
    rng = np.random.default_rng(11)
    for start, end, radius in _random_segment_cases(2, 100):
        axis = end - start
        normal = np.cross(axis, rng.normal(size=3))
        normal /= np.linalg.norm(normal)
        centre = start + rng.uniform(0.1, 0.9) * axis + rng.uniform(R + radius + 0.002, 0.3) * normal
        c = segment_clearances(start[None], end[None], np.array([[*centre, radius]]), R, tolerance=0.0)
        assert 0.0 < c.t[0, 0] < 1.0
        expected = _fcl_distance(fcl.Cylinder(R, float(np.linalg.norm(axis))), start, end, centre, radius)
        assert float(c.ds[0, 0]) == pytest.approx(expected, abs=1e-9)


def test_penetration_depth_matches_fcl_signed_distance():
    rng = np.random.default_rng(5)
    for start, end, radius in _random_segment_cases(3, 60):
        axis = end - start
        normal = np.cross(axis, rng.normal(size=3))
        normal /= np.linalg.norm(normal)
        centre = start + rng.uniform(0.2, 0.8) * axis + rng.uniform(0.3, 0.95) * (R + radius) * normal
        c = segment_clearances(start[None], end[None], np.array([[*centre, radius]]), R, tolerance=0.0)
        assert c.ds[0, 0] < 0.0
        expected = _fcl_distance(fcl.Capsule(R, float(np.linalg.norm(axis))), start, end, centre, radius, signed=True)
        assert float(c.ds[0, 0]) == pytest.approx(expected, abs=1e-5)


def test_clearances_are_vectorised_over_links_and_spheres(robot, backbone):
    """(M, 17) from one call equals Algorithm 1's double loop, pair by pair; the repulsion
    direction points from the sphere centre to the closest point."""
    disc, _ = discretize_modified(robot, backbone, sample_backbone(robot, backbone))
    pts = chain_points_from_frames(robot, disc.frames)
    rng = np.random.default_rng(3)
    spheres = np.column_stack((rng.uniform(-0.5, 0.1, (6, 3)), rng.uniform(0.02, 0.06, 6)))
    c = link_clearances(robot, disc.frames, spheres)
    assert c.ds.shape == (6, 17)
    for i, (*centre, r) in enumerate(spheres):
        for j in range(17):
            q0, q1 = pts[j], pts[j + 1]
            t = np.clip(np.dot(np.array(centre) - q0, q1 - q0) / np.dot(q1 - q0, q1 - q0), 0.0, 1.0)
            p = q0 + t * (q1 - q0)
            d = np.linalg.norm(np.array(centre) - p)
            assert c.ds[i, j] == pytest.approx(d - r - R - TOLERANCE_LENGTH, abs=1e-12)
            np.testing.assert_allclose(c.away[i, j], (p - centre) / d, atol=1e-12)
    assert c.d_min == pytest.approx(c.ds.min())


def test_a_sphere_centre_on_a_link_axis_still_has_a_repulsion_direction():
    start, end = np.zeros(3), np.array([0.1, 0.0, 0.0])
    c = segment_clearances(start[None], end[None], np.array([[0.05, 0.0, 0.0, 0.03]]), R)
    assert np.linalg.norm(c.away[0, 0]) == pytest.approx(1.0)
    assert abs(c.away[0, 0] @ (end - start)) < 1e-12


# ---- spheres and bad input ------------------------------------------------------------------------


def test_spheres_come_from_messages_mappings_and_arrays():
    msg_like = SimpleNamespace(id=7, centre=np.array([0.1, 0.2, 0.3]), radius=0.05)
    spheres = to_spheres([msg_like, {"id": 2, "center": [0, 0, 1], "radius": 0.02}])
    assert spheres == (Sphere((0.1, 0.2, 0.3), 0.05, 7), Sphere((0.0, 0.0, 1.0), 0.02, 2))
    assert to_spheres(np.array([[0, 0, 1, 0.1], [1, 1, 1, 0.2]]))[1] == Sphere((1, 1, 1), 0.2, 2)
    np.testing.assert_allclose(sphere_array(spheres), [[0.1, 0.2, 0.3, 0.05], [0, 0, 1, 0.02]])
    assert to_spheres(None) == () and to_spheres([]) == ()


@pytest.mark.parametrize("radius", [0.0, -0.05, float("nan"), float("inf"), "big"])
def test_a_bad_radius_is_refused_naming_the_sphere(radius):
    with pytest.raises(ValueError, match=r"sphere 4: radius must be a positive length"):
        to_spheres([{"id": 4, "centre": [0, 0, 1], "radius": radius}])


def test_bad_centres_and_duplicate_ids_are_refused():
    with pytest.raises(ValueError, match=r"sphere 3: centre must be 3 finite numbers"):
        Sphere((0.0, float("nan"), 1.0), 0.1, 3)
    with pytest.raises(ValueError, match=r"sphere ids must be unique, \[1\] repeated"):
        to_spheres([Sphere((0, 0, 1), 0.1, 1), Sphere((0, 1, 1), 0.1, 1)])


def test_spheres_on_the_base_or_holding_the_goal_are_bad_input(robot):
    base = base_chain_points(robot)
    on_base = Sphere(0.5 * (base[4] + base[5]) + [0, 0, 0.05], 0.03, 5)
    with pytest.raises(Refusal, match=r"sphere 5 overlaps the base part: .* mm inside the envelope of link_5") as exc:
        check_obstacles(robot, [on_base], np.array([-0.2, 0.05, 0.4]))
    assert exc.value.code == "bad_input"
    with pytest.raises(Refusal, match=r"sphere 9 contains the goal point"):
        check_obstacles(robot, [Sphere((-0.21, 0.05, 0.4), 0.02, 9)], np.array([-0.2, 0.05, 0.4]))
    plan = plan_head_pose(robot, [-0.2, 0.05, 0.4], [1, 0, 0], PlanOptions(obstacles=[on_base]))
    assert plan.status == "error" and plan.reason_code == "bad_input" and "sphere 5" in plan.reason
    plan = plan_head_pose(robot, [-0.2, 0.05, 0.4], [1, 0, 0], obstacles=[{"id": 1, "centre": [0, 0, 1], "radius": -1}])
    assert plan.reason_code == "bad_input" and "radius" in plan.reason


# ---- the move of the free control points ----------------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(st.integers(min_value=0, max_value=2**31 - 1), st.integers(min_value=1, max_value=6),
       st.integers(min_value=1, max_value=3))
def test_qp_move_is_the_least_norm_move_meeting_every_constraint(seed, rows, points):
    """Feasible linear constraints J δ >= b: δ meets them (up to the damping) and no feasible
    move is shorter (checked against random feasible moves)."""
    rng = np.random.default_rng(seed)
    jac = rng.normal(size=(rows, 3 * points))
    need = jac @ (rng.normal(size=3 * points) * 0.01) - rng.uniform(0.0, 0.01, rows)  # feasible by construction
    move = qp_move(jac, need)
    assert np.all(jac @ move >= need - 1e-5)
    for _ in range(20):
        other = move + rng.normal(size=move.shape) * 0.01
        if np.all(jac @ other >= need):
            assert np.linalg.norm(other) >= np.linalg.norm(move) - 1e-6


# ---- avoidance on single spheres with a known collision-free curve -----------------------------


def _witness_cases(robot, seed: int, n: int):
    """Single spheres with a collision-free curve by construction: a valid plain plan, a
    *witness* — the elevated quartic with G3 moved at random, re-solved (Eqs. 15-16) and
    discretized, valid — and a sphere that cuts into the quartic's chain at the upper link
    where the two chains are farthest apart, on the side away from the witness, which clears it."""
    rng = np.random.default_rng(seed)
    p0 = base_arc(robot).end
    cases = []
    while len(cases) < n:
        rho, az, el = rng.uniform(0.25, 0.6), rng.uniform(0, 2 * np.pi), rng.uniform(0.1, np.pi / 2)
        goal = p0 + rho * np.array([np.cos(az) * np.cos(el), np.sin(az) * np.cos(el), np.sin(el)])
        tangent = rng.normal(size=3)
        plain = plan_head_pose(robot, goal, tangent)
        if not plain.ok:
            continue
        bb = plain.backbone
        g = bezier.elevate(bb.control_points)
        g[3] += rng.normal(size=3) * 0.08
        try:
            upper = solve_end_control_point(g[:4], bb.goal, bb.tangent, bb.upper.length, 0.8 * bb.upper.lam)
        except Refusal:
            continue
        witness = Backbone(bb.arc, upper, bb.goal, bb.tangent)
        disc, _ = discretize_modified(robot, witness, sample_backbone(robot, witness))
        if not check_configuration(robot, disc.q).valid:
            continue
        quartic_pts = chain_points_from_frames(robot, plain.discretization.frames)
        witness_pts = chain_points_from_frames(robot, disc.frames)
        mq = 0.5 * (quartic_pts[:-1] + quartic_pts[1:])
        mw = 0.5 * (witness_pts[:-1] + witness_pts[1:])
        sep = np.linalg.norm(mq - mw, axis=1)
        sep[: robot.n_base_links + 1] = 0.0  # links 10..16: away from the base and the head
        sep[-1] = 0.0
        j = int(np.argmax(sep))
        if sep[j] < 0.02:
            continue
        r, depth = rng.uniform(0.02, 0.05), rng.uniform(0.002, min(0.5 * sep[j], 0.02))
        u = (mq[j] - mw[j]) / sep[j]
        sphere = Sphere(mq[j] + u * (r + R + TOLERANCE_LENGTH - depth), r, 1)
        arr = sphere_array([sphere])
        if chain_clearances(robot, witness_pts, arr).ds.min() < 1e-3 or chain_clearances(robot, quartic_pts, arr).ds.min() >= 0:
            continue
        try:
            check_obstacles(robot, [sphere], bb.goal)
        except Refusal:
            continue
        cases.append((goal, tangent, sphere))
    return cases


@pytest.fixture(scope="module")
def witness_cases(robot):
    return _witness_cases(robot, seed=0, n=16)


def test_single_spheres_with_a_collision_free_curve_are_avoided(robot, witness_cases):
    """Every seeded case is solved: collision-free (d_min > 0), valid, degree >= 5, with the
    arc length and the end tangent of the goal kept exactly and C² at the base."""
    arc = base_arc(robot)
    for goal, tangent, sphere in witness_cases:
        plan = plan_head_pose(robot, goal, tangent, PlanOptions(obstacles=[sphere]))
        assert plan.ok, plan.reason
        assert plan.min_obstacle_distance > 0.0
        assert plan.validity.valid
        ctrl = plan.backbone.control_points
        h = ctrl.shape[0] - 1
        assert plan.avoidance.degree == h >= 5 and plan.avoidance.iterations >= 1
        assert float(bezier.arc_length(ctrl)) == pytest.approx(robot.upper_length, abs=1e-9)
        end_tangent = h * (ctrl[-1] - ctrl[-2])
        np.testing.assert_allclose(end_tangent / np.linalg.norm(end_tangent), tangent / np.linalg.norm(tangent),
                                   atol=1e-12)
        np.testing.assert_allclose(ctrl[-1], goal, atol=0)
        np.testing.assert_allclose(ctrl[:3], continuity_control_points(arc, degree=h), atol=1e-12)


def test_several_spheres_at_once(robot):
    """Two spheres on both sides of the quartic's chain (one in its way, one where the naive
    push would go) are cleared together."""
    goal, tangent = np.array([-0.1702, 0.1667, 0.3199]), np.array([0.1947, 0.9809, 0.0])
    spheres = [Sphere((-0.281767, 0.035917, 0.319962), 0.05, 1), Sphere((-0.116983, 0.00319943, 0.319914), 0.05, 2)]
    plain = plan_head_pose(robot, goal, tangent, PlanOptions(obstacles=spheres, avoid=False))
    assert plain.min_obstacle_distance < 0.0 and plain.reason_code == "obstacle"
    assert "avoidance off" in plain.reason
    plan = plan_head_pose(robot, goal, tangent, PlanOptions(obstacles=spheres))
    assert plan.ok, plan.reason
    assert plan.min_obstacle_distance > 0.0 and plan.backbone.degree >= 5


def test_a_sphere_at_the_head_link_fails_with_a_clear_report(robot):
    goal, tangent = np.array([-0.2, 0.05, 0.4]), np.array([1.0, 0.0, 0.0])
    sphere = Sphere(goal - [0.02, 0.0, -0.04], 0.03, 3)  # over the head link, not holding the goal
    plan = plan_head_pose(robot, goal, tangent, PlanOptions(obstacles=[sphere]))
    assert plan.status == "error" and plan.reason_code == "obstacle"
    assert "link_17" in plan.reason and "sphere 3" in plan.reason and "mm inside" in plan.reason
    assert plan.avoidance.success is False and plan.min_obstacle_distance < 0.0


def test_a_curve_not_found_reports_link_sphere_and_depth(robot):
    """When the moves run out (here: no moves allowed at all) the failure names the link, the
    sphere and how deep, and the plan still carries the chain it checked."""
    goal, tangent = np.array([-0.1702, 0.1667, 0.3199]), np.array([0.1947, 0.9809, 0.0])
    sphere = Sphere((-0.281767, 0.035917, 0.319962), 0.05, 8)
    options = PlanOptions(obstacles=[sphere], avoidance=AvoidanceOptions(max_iterations=0))
    plan = plan_head_pose(robot, goal, tangent, options)
    assert plan.status == "error" and plan.reason_code == "obstacle"
    assert plan.reason.startswith("no collision-free curve up to degree 7 (the iteration limit was reached, 0 moves")
    assert "link_15 is" in plan.reason and "mm inside the envelope of sphere 8" in plan.reason
    assert plan.q is not None and plan.min_obstacle_distance < 0.0
    out = plan_to_dict(robot, plan)
    assert out["min_obstacle_distance"] < 0 and out["obstacle_closest"]["link"] == "link_15"
    assert out["obstacle_closest"]["sphere"] == 8 and out["avoidance"]["success"] is False


# ---- the plan façade stays backwards compatible -------------------------------------------------


def test_without_obstacles_the_plan_is_unchanged(robot):
    goal, tangent = [-0.2, 0.05, 0.4], [1, 0, 0]
    a = plan_head_pose(robot, goal, tangent)
    b = plan_head_pose(robot, goal, tangent, PlanOptions(obstacles=()))
    np.testing.assert_array_equal(a.q, b.q)
    assert a.avoidance is None and a.min_obstacle_distance is None
    assert plan_to_dict(robot, a)["min_obstacle_distance"] is None


def test_a_far_sphere_keeps_the_quartic_and_reports_its_distance(robot):
    goal, tangent = [-0.2, 0.05, 0.4], [1, 0, 0]
    plain = plan_head_pose(robot, goal, tangent)
    plan = plan_head_pose(robot, goal, tangent, obstacles=np.array([[0.3, -0.3, 0.6, 0.05]]))
    assert plan.ok and plan.backbone.degree == 4 and plan.avoidance.iterations == 0
    np.testing.assert_allclose(plan.q, plain.q, atol=1e-12)
    # independently: dense points on every link axis, distance to the centre minus r, R and l_t
    pts = chain_points_from_frames(robot, plan.discretization.frames)
    s = np.linspace(0.0, 1.0, 4001)[:, None, None]
    dense = (pts[:-1] + s * (pts[1:] - pts[:-1])).reshape(-1, 3)
    expected = np.linalg.norm(dense - [0.3, -0.3, 0.6], axis=1).min() - 0.05 - robot.envelope_radius - TOLERANCE_LENGTH
    assert plan.min_obstacle_distance == pytest.approx(float(expected), abs=1e-6)
    assert math.isfinite(plan_to_dict(robot, plan)["min_obstacle_distance"])


# ---- one step of the search, on its own -------------------------------------------------------


def test_one_avoidance_step_lowers_the_penalty_and_keeps_the_curve_fixed_where_it_must(robot, witness_cases):
    """:func:`avoidance_step` from the elevated quartic of a colliding case: a move that lowers
    Φ keeps G0..G2 (C² at the base), the goal, the end tangent and the upper part's arc length;
    with no leverage allowed (max_move ~ 0) it elevates instead, and the curve is unchanged."""
    from snake_head_planner.avoidance.elevation import avoidance_step, start_iterate
    from snake_head_planner.avoidance.obstacle_model import ChainModel
    from snake_head_planner.curves.backbone import build_backbone

    goal, tangent, sphere = witness_cases[0]
    bb = build_backbone(robot, goal, tangent)
    options = AvoidanceOptions()
    model = ChainModel(robot, bb, sphere_array([sphere]), options, TOLERANCE_LENGTH)
    it = start_iterate(model, bezier.elevate(bb.control_points))
    assert it.phi > 0.0 and it.ctrl.shape[0] == 6
    moved, outcome = avoidance_step(model, it, options)
    while outcome == "elevated":  # too little leverage at this degree: the same curve, one more point
        assert moved.ctrl.shape[0] <= options.max_degree + 1 and moved.phi == it.phi
        moved, outcome = avoidance_step(model, moved, options)
    assert outcome == "moved" and moved.phi < it.phi
    np.testing.assert_allclose(moved.ctrl[:3], bezier.elevate(bb.control_points, moved.ctrl.shape[0] - 5)[:3],
                               atol=1e-15)
    np.testing.assert_allclose(moved.ctrl[-1], bb.goal, atol=0)
    end = moved.ctrl[-1] - moved.ctrl[-2]
    np.testing.assert_allclose(end / np.linalg.norm(end), bb.tangent, atol=1e-12)
    assert float(bezier.arc_length(moved.ctrl)) == pytest.approx(bb.upper.length, abs=1e-6)
    # no leverage: the degree goes up, the curve stays
    elevated, outcome = avoidance_step(model, it, dataclasses.replace(options, max_move=1e-12))
    assert outcome == "elevated" and elevated.ctrl.shape[0] == 7
    t = np.linspace(0.0, 1.0, 50)
    np.testing.assert_allclose(bezier.evaluate(elevated.ctrl, t), bezier.evaluate(it.ctrl, t), atol=1e-12)
    # at the largest degree and with no leverage, the step may only stall or move (never elevate)
    _, outcome = avoidance_step(model, it, dataclasses.replace(options, max_move=1e-12, max_degree=5))
    assert outcome in ("stalled", "moved")


def test_segment_distances_are_segment_clearances_ds():
    """The ds-only path (the sim's min obstacle distance) gives segment_clearances' ds bit for bit:
    2,000 seeded chains and sphere sets, degenerate segments and centres on an axis among them."""
    rng = np.random.default_rng(27)
    for case in range(2000):
        n, m = int(rng.integers(1, 18)), int(rng.integers(1, 6))
        points = rng.normal(scale=0.3, size=(n + 1, 3))
        if case % 10 == 0:
            points[1] = points[0]  # a zero-length segment
        spheres = np.column_stack((rng.normal(scale=0.3, size=(m, 3)), rng.uniform(0.01, 0.2, m)))
        if case % 10 == 1:
            spheres[0, :3] = 0.5 * (points[0] + points[1])  # a centre on a segment's axis
        full = segment_clearances(points[:-1], points[1:], spheres, 0.03, TOLERANCE_LENGTH).ds
        assert np.array_equal(segment_distances(points[:-1], points[1:], spheres, 0.03, TOLERANCE_LENGTH), full)
