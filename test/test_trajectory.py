"""The trajectory core: head path, keyframes, timing under rate limits, ZMP slow-down, splicing."""

from __future__ import annotations

import dataclasses
import re
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from quintic import quintic_at
from snake_head_planner.curves.backbone import build_backbone
from snake_head_planner.discretize.discretization import discretize_curvature_torsion
from snake_head_planner.judge import stability
from snake_head_planner.judge.acceptance import Acceptance
from snake_head_planner.judge.collision import SelfCollisionModel
from snake_head_planner.judge.validity import box_corners
from snake_head_planner.judge.zmp import zmp_of_motion
from snake_head_planner.model.kinematics import chain_points, link_frames
from snake_head_planner.model.reasons import ReasonCode
from snake_head_planner.model.robot import load_robot
from snake_head_planner.model.tolerances import TOLERANCE_LENGTH
from snake_head_planner.motion import head_path as hp, replan, trajectory as tj
from snake_head_planner.motion.plan import PlanOptions, plan_head_pose
from snake_head_planner.motion.replan import rest_state
from snake_head_planner.motion.timing import MotionState

TOLERANCE_LIMIT = 1e-9  # rad: round-off of joints meant to sit on a limit

# A raised, valid configuration to start from, and goals reachable from it through valid
# keyframes (from the flat rest configuration only some are: see test_from_rest_...).
START_GOAL = ([-0.1, 0.1, 0.45], [0.0, 1.0, 1.0])
GOAL_B = ([-0.35, 0.15, 0.55], [0.0, 1.0, 1.0])
GOAL_C = ([-0.15, 0.2, 0.25], [0.0, 1.0, 0.0])
GOAL_D = ([-0.3, 0.0, 0.25], [1.0, 0.0, 0.0])
CONFIG = tj.TrajectoryConfig()
RATE_TOL = 1e-6  # relative, round-off of the spline
FAST = dict(joint_velocity_limit=20.0, joint_acceleration_limit=200.0)  # rad/s, rad/s^2: fast enough to tip the robot


@pytest.fixture(scope="module")
def robot():
    return load_robot()


@pytest.fixture(scope="module")
def start(robot):
    plan = plan_head_pose(robot, *START_GOAL)
    assert plan.ok
    return MotionState.at_rest(plan.q)


@pytest.fixture(scope="module")
def result_b(robot, start):
    result = tj.plan_trajectory(robot, start, *GOAL_B, CONFIG)
    assert result.ok, result.reason
    return result


def _dense(traj: tj.Trajectory, n: int = 400):
    t = np.linspace(0.0, traj.duration, n)
    return t, traj.spline(t), traj.spline(t, 1), traj.spline(t, 2)


def _assert_valid_motion(robot, traj: tj.Trajectory, start: MotionState, config=CONFIG) -> None:
    assert traj.times[0] == 0.0 and np.all(np.diff(traj.times) > 0.0)
    assert traj.positions.shape == traj.velocities.shape == traj.accelerations.shape == (traj.times.size, 16)
    np.testing.assert_allclose(traj.positions[0], start.q, atol=1e-9)
    np.testing.assert_allclose(traj.velocities[0], start.qd, atol=1e-9)
    np.testing.assert_allclose(traj.accelerations[0], start.qdd, atol=1e-7)
    np.testing.assert_array_equal(traj.velocities[-1], 0.0)
    np.testing.assert_array_equal(traj.accelerations[-1], 0.0)
    _, q, qd, qdd = _dense(traj)
    assert np.all(robot.limit_violation(q) == 0.0)
    assert np.abs(qd).max() <= config.joint_velocity_limit * (1 + RATE_TOL)
    assert np.abs(qdd).max() <= config.joint_acceleration_limit * (1 + RATE_TOL)
    # the output points are samples of the spline, and a receiver's quintic between them is the spline
    np.testing.assert_allclose(traj.spline(traj.times[:-1]), traj.positions[:-1], atol=1e-12)
    for t in np.linspace(0.0, traj.duration, 97)[:-1]:
        got = quintic_at(traj.times, traj.positions, traj.velocities, traj.accelerations, t)
        for order, value in enumerate(got):
            np.testing.assert_allclose(value, traj.spline(t, order), atol=1e-9)


# ---- geometry helpers --------------------------------------------------------------------------


def test_head_path_spacing_ends_and_unit_tangents():
    tips, tangents = hp.head_path(np.zeros(3), np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 0.45]),
                                  np.array([0.0, 0.0, 1.0]), spacing=0.1, angle_step=0.35)
    assert tips.shape == tangents.shape == (5, 3)  # ceil(0.45 / 0.1) = 5 beats ceil((pi/2) / 0.35) = 5
    np.testing.assert_allclose(tips[-1], [0.0, 0.0, 0.45])
    np.testing.assert_allclose(tangents[-1], [0.0, 0.0, 1.0])
    np.testing.assert_allclose(np.linalg.norm(tangents, axis=1), 1.0)
    steps = np.linalg.norm(np.diff(np.vstack((np.zeros(3), tips)), axis=0), axis=1)
    assert np.all(steps <= 0.1 + 1e-12)
    turns = np.arccos(np.clip(np.einsum("ij,ij->i", tangents[:-1], tangents[1:]), -1, 1))
    np.testing.assert_allclose(turns, turns[0])  # slerp turns evenly


def test_slerp_between_opposite_tangents_turns_through_up():
    out = hp.slerp(np.array([1.0, 0.0, 0.0]), np.array([-1.0, 0.0, 0.0]), np.array([0.0, 0.5, 1.0]))
    np.testing.assert_allclose(out, [[1, 0, 0], [0, 0, 1], [-1, 0, 0]], atol=1e-12)


def test_obstacle_distance_matches_sampled_links(robot, start):
    frames = link_frames(robot, start.q)
    spheres = np.array([[-0.2, 0.05, 0.35, 0.05], [0.3, 0.3, 0.1, 0.02]])
    pts = chain_points(robot, start.q)
    s = np.linspace(0.0, 1.0, 2001)[:, None, None]
    samples = (pts[:-1] + s * (pts[1:] - pts[:-1])).reshape(-1, 3)
    brute = (np.linalg.norm(samples[:, None, :] - spheres[:, :3], axis=-1) - spheres[:, 3]).min()
    expected = brute - robot.envelope_radius - TOLERANCE_LENGTH
    acceptance = Acceptance(robot)
    assert abs(float(acceptance.d_min(frames, spheres)) - expected) < 1e-4
    assert np.isinf(acceptance.d_min(frames, np.zeros((0, 4))))


def test_contact_polygon_holds_the_robot_at_rest(robot):
    rest = rest_state(robot).q
    frames = link_frames(robot, rest)
    points = chain_points(robot, rest)
    com = stability.centre_of_mass(robot, frames)[:2]
    # Eq. (25)'s base joints alone leave the flat upper part (and the centre of mass) outside ...
    base_only = stability._hull_ccw(points[: robot.n_base_links + 1, :2])
    assert stability.signed_margin(base_only, com) < 0.0
    # ... the support polygon has the whole chain on the ground
    assert stability.static_stability(robot, rest).margin > 0.0
    assert stability.support_margins(robot, frames[None], com[None])[0] > 0.0
    poly = stability.support_polygon(robot, points)
    assert poly.shape[0] >= 3 and stability.signed_margin(poly, points[:, :2]).min() > -1e-9


# ---- planning a trajectory -----------------------------------------------------------------------


def test_trajectory_reaches_the_goal_within_limits(robot, start, result_b):
    traj = result_b.trajectory
    _assert_valid_motion(robot, traj, start)
    plan = result_b.goal_plan
    np.testing.assert_allclose(traj.positions[-1], plan.q, atol=1e-12)
    tip = chain_points(robot, traj.positions[-1])[-1]
    assert abs(np.linalg.norm(tip - GOAL_B[0]) - plan.head_error) < 1e-9
    # the spline passes through every keyframe, the start first and the goal last
    np.testing.assert_allclose(traj.spline(traj.keyframe_times), traj.keyframes, atol=1e-9)
    np.testing.assert_allclose(traj.keyframes[0], start.q)
    assert traj.keyframes.shape[0] == result_b.head_positions.shape[0] + 1 - len(result_b.keyframes_dropped)
    assert result_b.min_zmp_margin >= CONFIG.zmp_margin
    assert result_b.min_self_distance >= 0.0 and result_b.min_ground_clearance >= 0.0
    assert result_b.min_obstacle_distance is None


def test_trajectory_is_c2_across_keyframes(result_b):
    spline, eps = result_b.trajectory.spline, 1e-7
    for knot in result_b.trajectory.keyframe_times[1:-1]:
        for order in (0, 1, 2):
            assert np.abs(spline(knot + eps, order) - spline(knot - eps, order)).max() < 1e-4


def test_intermediate_keyframes_are_valid_configurations(robot, result_b):
    """Each keyframe, judged independently of the acceptance object: within the limits, every
    non-adjacent box pair apart by brute-force FCL, no box corner under the ground, and the
    centre of mass more than the ZMP margin inside the support polygon."""
    model = SelfCollisionModel(robot)
    for q in result_b.trajectory.keyframes[1:]:
        frames = link_frames(robot, q)
        assert robot.limit_violation(q).max() <= TOLERANCE_LIMIT
        assert model.pair_distances(frames).min() > -1e-9
        corners_z = frames[:, None, 2, 3] + np.einsum("ja,jka->jk", frames[:, 2, :3], box_corners(robot))
        assert corners_z[robot.n_base_links:].min() - robot.ground_z > -1e-9
        assert stability.static_stability(robot, q).margin > CONFIG.zmp_margin


@pytest.fixture(scope="module")
def fast_robot(robot):
    """The robot with servos fast enough for FAST's 20 rad/s (robot.yaml says 3 rad/s)."""
    return dataclasses.replace(robot, velocity_limit=FAST["joint_velocity_limit"])


def test_fast_limits_are_slowed_down_for_the_zmp(fast_robot, start):
    robot = fast_robot
    careless = tj.plan_trajectory(robot, start, *GOAL_D, tj.TrajectoryConfig(**FAST, zmp_margin=-1.0))
    assert careless.ok and careless.min_zmp_margin < 0.0  # the ZMP leaves the support polygon
    config = tj.TrajectoryConfig(**FAST, zmp_margin=0.005, max_slowdown=20.0)
    careful = tj.plan_trajectory(robot, start, *GOAL_D, config)
    assert careful.ok, careful.reason
    assert careful.slowdown > 1.0 and careful.min_zmp_margin >= 0.005
    assert careful.trajectory.duration > careless.trajectory.duration
    _assert_valid_motion(robot, careful.trajectory, start, config)
    # the margin is that of the published motion: recompute it independently on a fine grid
    t = np.linspace(0.0, careful.trajectory.duration, 600)
    q = careful.trajectory.spline(t)
    zmp = zmp_of_motion(robot, q, t)
    margin = stability.support_margins(robot, link_frames(robot, q), zmp)
    assert margin[5:-5].min() > 0.0


def test_the_zmp_swing_is_scaled_by_the_dynamic_factor_before_the_margin_test(fast_robot, start):
    """With zmp_dynamic_factor γ the published motion keeps c + γ (zmp − c) inside the support
    polygon by zmp_margin, recomputed here from the motion itself; γ = 1 is the rigid model, whose
    motion is faster and whose swing, scaled by 2, leaves that margin."""
    robot = fast_robot
    rigid_config = tj.TrajectoryConfig(**FAST, zmp_margin=0.005, max_slowdown=20.0, zmp_dynamic_factor=1.0)
    rigid = tj.plan_trajectory(robot, start, *GOAL_D, rigid_config)
    config = dataclasses.replace(rigid_config, zmp_dynamic_factor=2.0)
    scaled = tj.plan_trajectory(robot, start, *GOAL_D, config)
    assert rigid.ok and scaled.ok, (rigid.reason, scaled.reason)
    assert scaled.trajectory.duration > rigid.trajectory.duration * 1.05
    _assert_valid_motion(robot, scaled.trajectory, start, config)

    def scaled_margin(trajectory, factor):
        t = np.linspace(0.0, trajectory.duration, 1200)
        q = trajectory.spline(t)
        frames = link_frames(robot, q)
        com = stability.centre_of_mass(robot, frames)[:, :2]
        zmp = com + factor * (zmp_of_motion(robot, q, t) - com)
        return stability.support_margins(robot, frames, zmp)[5:-5].min()

    assert scaled_margin(scaled.trajectory, 2.0) > 0.005 - 5e-4
    assert scaled_margin(rigid.trajectory, 2.0) < 0.005 - 1e-3
    assert scaled.min_zmp_margin >= 0.005


@pytest.mark.parametrize("factor", [0.5, float("nan"), float("inf")])
def test_a_dynamic_factor_below_one_is_refused(factor):
    with pytest.raises(ValueError, match="zmp_dynamic_factor"):
        tj.TrajectoryConfig(zmp_dynamic_factor=factor)


def test_too_little_slowdown_allowed_refuses_as_unstable(fast_robot, start):
    robot = fast_robot
    config = tj.TrajectoryConfig(**FAST, zmp_margin=0.005, max_slowdown=1.0)  # no slow-down allowed
    result = tj.plan_trajectory(robot, start, *GOAL_D, config)
    assert not result.ok and result.reason_code == "unstable" and result.trajectory is None
    assert "ZMP" in result.reason


@pytest.mark.parametrize(
    ("position", "tangent", "code"),
    [
        ([2.0, 2.0, 0.5], [0.0, 0.0, 1.0], "unreachable"),
        ([-0.2, 0.0, -0.1], [0.0, 0.0, 1.0], "below_ground"),
        ([float("nan"), 0.0, 0.3], [0.0, 0.0, 1.0], "bad_input"),
        ([-0.3, 0.0, 0.3], [0.0, 0.0, 0.0], "bad_input"),
    ],
)
def test_bad_goals_are_refused_with_a_code(robot, start, position, tangent, code):
    result = tj.plan_trajectory(robot, start, position, tangent, CONFIG)
    assert not result.ok and result.reason_code == code and result.reason and result.trajectory is None


def test_a_goal_needing_a_joint_past_its_limit_is_refused(robot, start):
    """With the curvature–torsion method (no bounded fit) this goal's angles pass ±99°, checked
    independently; the planner refuses it with the code joint_limits, naming the joints."""
    goal = ([-0.2, 0.1, 0.3], [-1.0, 0.0, -0.5])
    ct = discretize_curvature_torsion(robot, build_backbone(robot, *goal))
    over = [robot.joint_names[j] for j in np.flatnonzero(np.abs(ct.q) > robot.upper_limits)]
    assert over
    config = tj.TrajectoryConfig(plan_options=PlanOptions(method="curvature_torsion"))
    result = tj.plan_trajectory(robot, start, *goal, config)
    assert not result.ok and result.reason_code == "joint_limits" and result.trajectory is None
    assert all(name in result.reason for name in over)


def test_a_motion_resting_on_a_joint_limit_is_not_refused_for_round_off(robot, start):
    """The modified fit leaves joints exactly on a limit; the quintic through such keyframes
    lands an ulp beyond it (2.2e-16 rad here was refused as 'leaves the joint limits')."""
    result = tj.plan_trajectory(robot, start, [-0.1, 0.1, 0.45], [0.0, -1.0, 0.0], CONFIG)
    assert result.ok, result.reason
    q = result.trajectory.positions
    assert np.isclose(np.abs(q).max(), robot.upper_limits.max(), atol=1e-9)  # it does rest on a limit
    assert np.all(np.abs(q) <= robot.upper_limits + 1e-9)


def test_from_rest_the_head_path_or_else_a_joint_space_path_reaches_the_goal(robot):
    rest = rest_state(robot)
    # From rest the straight head path cannot take its first step: the paper's shape a few cm
    # from the rest tip is refused (the flat upper part lifted while it lies beyond the base),
    # so the path is given up as "ground" at once ...
    head_only = tj.plan_trajectory(robot, rest, *START_GOAL, dataclasses.replace(CONFIG, joint_space=False))
    assert not head_only.ok and head_only.reason_code == "ground" and "first keyframe" in head_only.reason
    assert len(head_only.keyframes_dropped) == 1
    tips, tangents = hp.head_path(*hp.head_pose(robot, rest.q), head_only.goal_plan.goal,
                                  head_only.goal_plan.tangent, CONFIG.keyframe_spacing, CONFIG.keyframe_angle)
    assert np.linalg.norm(tips[0] - hp.head_pose(robot, rest.q)[0]) <= CONFIG.keyframe_spacing + 1e-12
    first = tj.plan_keyframe(robot, tips[0], tangents[0], CONFIG.plan_options, rest.q, None, CONFIG.acceptance(robot))
    assert not first.ok and first.reason in head_only.reason
    raised = tj.plan_trajectory(robot, rest, *START_GOAL, CONFIG)
    assert raised.ok, raised.reason
    assert raised.motion == "joint_space" and raised.joint_path.ok
    _assert_valid_motion(robot, raised.trajectory, rest)
    assert raised.min_com_margin > CONFIG.zmp_margin and raised.min_zmp_margin >= CONFIG.zmp_margin
    # ... to this goal too ...
    head_only = tj.plan_trajectory(robot, rest, *GOAL_B, dataclasses.replace(CONFIG, joint_space=False))
    assert not head_only.ok and head_only.reason_code == "ground" and "first keyframe" in head_only.reason
    # ... a joint-space path (OMPL) lifts the upper part off the ground first
    result = tj.plan_trajectory(robot, rest, *GOAL_B, CONFIG)
    assert result.ok, result.reason
    assert result.motion == "joint_space" and result.joint_path.ok
    _assert_valid_motion(robot, result.trajectory, rest)
    np.testing.assert_allclose(result.trajectory.positions[-1], result.goal_plan.q, atol=1e-9)
    assert result.min_zmp_margin >= CONFIG.zmp_margin
    # independently of the planner's checks: the statically judged CoM margin at 200 samples
    t = np.linspace(0.0, result.trajectory.duration, 200)
    margins = [stability.static_stability(robot, q).margin for q in result.trajectory.spline(t)]
    assert min(margins) > CONFIG.zmp_margin


def test_links_leave_the_ground_at_a_share_of_the_acceleration_limit(robot):
    # the lift-off jolt (tolerances.CONTACT_ACCELERATION_SHARE): wherever a chain point from joint
    # 10 on lies within CONTACT_HOLD of the ground, judged here from the chain's own heights
    from snake_head_planner.model.tolerances import CONTACT_ACCELERATION_SHARE, CONTACT_HOLD

    result = tj.plan_trajectory(robot, rest_state(robot), *START_GOAL, CONFIG)
    assert result.ok and result.motion == "joint_space"
    t = np.arange(0.0, result.trajectory.duration, 0.005)
    q, qdd = result.trajectory.spline(t), result.trajectory.spline(t, 2)
    low = chain_points(robot, q)[:, 10:, 2].min(axis=1) <= CONTACT_HOLD
    assert low.any() and (~low).any()
    peak = np.abs(qdd).max(axis=1)
    assert peak[low].max() <= CONTACT_ACCELERATION_SHARE * CONFIG.joint_acceleration_limit * (1 + RATE_TOL)
    assert peak[~low].max() > CONTACT_ACCELERATION_SHARE * CONFIG.joint_acceleration_limit  # in the air: the full limit


def test_no_path_within_a_tiny_budget_is_refused_with_its_code(robot):
    """From rest to GOAL_B, a sphere where the unobstructed joint-space motion passes half-way
    (clear of start and goal) makes the straight segments invalid: within a 1 ms time cap the
    search finds nothing, and the refusal says so, that the cap ran out, and why the head path
    failed."""
    rest = rest_state(robot)
    free = tj.plan_trajectory(robot, rest, *GOAL_B, CONFIG)
    assert free.ok and free.motion == "joint_space"
    middle = chain_points(robot, free.trajectory.spline(0.5 * free.trajectory.duration))[14]
    sphere = np.array([[*middle, 0.03]])
    config = dataclasses.replace(CONFIG, planning_time=0.001)
    result = tj.plan_trajectory(robot, rest, *GOAL_B, config, obstacles=sphere)
    assert not result.ok and result.reason_code == "no_path" and result.trajectory is None
    # the lift of the flat upper part (or the motion in the air) is what found nothing
    assert re.search(r"^no (joint-space path|lift of the links resting on the ground at the start) found: the "
                     r"planning_time safety cap of 0.001 s ran out after \d+ of planning_work = \d+ state checks",
                     result.reason), result.reason
    assert "head path was refused (ground" in result.reason
    assert result.joint_path is not None and result.joint_path.code is ReasonCode.NO_PATH
    assert result.joint_path.exhausted == "planning_time"


def test_obstacles_are_refused_with_avoidance_and_reported_without(robot, start, result_b):
    tip = chain_points(robot, result_b.trajectory.positions[-1])[-1]
    sphere = np.array([[*tip, 0.03]])
    refused = tj.plan_trajectory(robot, start, *GOAL_B, CONFIG, obstacles=sphere)
    # a sphere around the goal point itself is bad input, not something to avoid
    assert not refused.ok and refused.reason_code == "bad_input" and "contains the goal" in refused.reason
    ignored = tj.plan_trajectory(robot, start, *GOAL_B, tj.TrajectoryConfig(avoidance=False), obstacles=sphere)
    assert ignored.ok and ignored.min_obstacle_distance < 0.0
    far = tj.plan_trajectory(robot, start, *GOAL_B, CONFIG, obstacles=np.array([[1.0, 1.0, 1.0, 0.05]]))
    assert far.ok and far.min_obstacle_distance > 0.5


# ---- goals while moving ----------------------------------------------------------------------------


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(fraction=st.floats(0.05, 0.95), goal=st.sampled_from([GOAL_C, START_GOAL]))
def test_replanning_mid_motion_is_continuous(robot, start, result_b, fraction, goal):
    active = replan.ActiveTrajectory(100.0, result_b.trajectory, "b", np.array(GOAL_B[0]), np.array(GOAL_B[1]))
    now = 100.0 + fraction * result_b.trajectory.duration
    state, origin = replan.replan_start(active, None, robot, now, 0.0)
    assert origin == now
    result = tj.plan_trajectory(robot, state, *goal, CONFIG)
    assert result.ok, result.reason
    _assert_valid_motion(robot, result.trajectory, state)
    # position, velocity and acceleration continuous at the splice
    old = result_b.trajectory.spline
    t = fraction * result_b.trajectory.duration
    for order in (0, 1, 2):
        np.testing.assert_allclose(result.trajectory.spline(0.0, order), old(t, order), atol=1e-7)


def test_rate_limits_hold_between_the_check_samples(robot, result_b):
    """A splice at 76.6 % of the motion to GOAL_C peaked at 2.0014 rad/s² between the 20 ms
    timing samples (limit 2): the timing now also checks the true velocity and acceleration
    peaks. Checked here on a grid 0.1 ms fine."""
    active = replan.ActiveTrajectory(100.0, result_b.trajectory, "b", np.array(GOAL_B[0]), np.array(GOAL_B[1]))
    state, _ = replan.replan_start(active, None, robot, 100.0 + 0.765625 * result_b.trajectory.duration, 0.0)
    result = tj.plan_trajectory(robot, state, *GOAL_C, CONFIG)
    assert result.ok, result.reason
    t = np.arange(0.0, result.trajectory.duration, 1e-4)
    assert np.abs(result.trajectory.spline(t, 1)).max() <= CONFIG.joint_velocity_limit * (1 + RATE_TOL)
    assert np.abs(result.trajectory.spline(t, 2)).max() <= CONFIG.joint_acceleration_limit * (1 + RATE_TOL)


def test_a_far_splice_message_carries_the_old_motion_up_to_it(robot, result_b):
    from snake_head_planner.motion.replan import PREFIX_DT, outgoing, splice_lead

    old = replan.ActiveTrajectory(10.0, result_b.trajectory, "b", np.array(GOAL_B[0]), np.array(GOAL_B[1]))
    new = result_b.trajectory
    near = outgoing(new, 12.0, 12.0 - 0.01, old)  # within one prefix step: the new motion alone
    assert near.start == 12.0 and near.times is new.times
    send_at, origin = 10.4, 11.3  # a plan that took longer than the delivery lead
    far = outgoing(new, origin, send_at, old)
    assert far.start == send_at
    n_old = far.times.size - new.times.size
    np.testing.assert_allclose(far.times[n_old:], new.times + (origin - send_at), atol=1e-12)
    assert np.all(np.diff(far.times) > 1e-3) and np.diff(far.times[:n_old + 1]).max() <= 1.25 * PREFIX_DT
    # the receiver's quintic between the points is the old motion up to its last point, the new one
    # after its first (``new`` here does not start on ``old``: nothing is asked between the two)
    for t in np.linspace(0.0, far.times[-1], 3001)[:-1]:
        if far.times[n_old - 1] < t < far.times[n_old]:
            continue
        want = old.state_at_time(send_at + t) if t < far.times[n_old] else new.state_at(send_at + t - origin)
        got = quintic_at(far.times, far.q, far.qd, far.qdd, t)
        for a, b in zip(got, (want.q, want.qd, want.qdd)):
            np.testing.assert_allclose(a, b, atol=1e-9)
    np.testing.assert_array_equal(far.q[n_old:], new.positions)
    assert splice_lead(0.3, []) == 0.3 and splice_lead(0.3, [0.1, 2.0, 0.5]) == pytest.approx(3.0)


def test_replan_start_after_the_end_uses_the_measured_state(robot, result_b):
    active = replan.ActiveTrajectory(0.0, result_b.trajectory, "b", np.array(GOAL_B[0]), np.array(GOAL_B[1]))
    q = result_b.trajectory.positions[-1] + 0.01
    settling = MotionState(q, np.full(16, 0.1), np.full(16, 2.0))  # the loop settling after a motion
    state, origin = replan.replan_start(active, settling, robot, result_b.trajectory.duration - 0.1, 0.3)
    assert origin == active.end  # not before the running motion has got there
    assert replan.replan_start(active, settling, robot, result_b.trajectory.duration + 0.1, 0.3)[1] is None  # ended
    # at rest on the last point, where the receiver holds (not 0.01 rad off, where it was measured)
    np.testing.assert_array_equal(state.q, result_b.trajectory.positions[-1])
    np.testing.assert_array_equal(state.qd, 0.0)
    np.testing.assert_array_equal(state.qdd, 0.0)
    state, _ = replan.replan_start(None, settling, robot, 0.0, 0.3)  # no trajectory of its own: measured, at rest
    np.testing.assert_array_equal(state.q, q)
    np.testing.assert_array_equal(state.qd, 0.0)
    flung = MotionState(q, np.full(16, 2.0 * robot.velocity_limit), np.zeros(16))
    state, _ = replan.replan_start(None, flung, robot, 0.0, 0.3)
    assert state is flung  # kept for plan_trajectory to refuse as too fast
    assert tj.plan_trajectory(robot, state, *GOAL_B, CONFIG).reason_code == "bad_input"
    state, origin = replan.replan_start(None, None, robot, 0.0, 0.3)
    np.testing.assert_allclose(state.q, rest_state(robot).q)


def test_stop_comes_to_rest_within_limits(robot, result_b):
    moving = result_b.trajectory.state_at(0.4 * result_b.trajectory.duration)
    assert np.abs(moving.qd).max() > 0.1
    stop = replan.stop_trajectory(robot, moving, CONFIG)
    _assert_valid_motion(robot, stop, moving)
    assert stop.duration < 2.0


def test_remaining_clearance_sees_a_sphere_ahead(robot, result_b):
    active = replan.ActiveTrajectory(0.0, result_b.trajectory, "b", np.array(GOAL_B[0]), np.array(GOAL_B[1]))
    tip = chain_points(robot, result_b.trajectory.positions[-1])[-1]
    assert replan.remaining_clearance(Acceptance(robot), active, 0.5, np.array([[*tip, 0.03]])) < 0.0
    assert replan.needs_replan(Acceptance(robot), active, 0.5, np.array([[*tip, 0.03]]), avoidance=True)
    assert not replan.needs_replan(Acceptance(robot), active, 0.5, np.array([[*tip, 0.03]]), avoidance=False)
    assert replan.remaining_clearance(Acceptance(robot), active, 0.5, np.array([[2.0, 2.0, 2.0, 0.03]])) > 1.0


def test_status_values_carry_the_spec_numbers(result_b):
    values = tj.result_values(result_b)
    for key in ("discretization_error", "method", "energy_max", "stability_margin", "planning_ms"):
        assert key in values
    assert "min_obstacle_distance" not in values  # no obstacles: not computed
    assert values["duration_s"] == result_b.trajectory.duration


def test_core_imports_without_rclpy():
    code = "import sys; sys.modules['rclpy'] = None; import snake_head_planner.motion.trajectory"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_a_start_faster_than_the_limits_is_planned_without_exceeding_it(robot):
    """A splice or a sim overshoot can start above the planner's rate limit: the motion keeps
    that rate at most (no stretch can change the start), and an impossible start is refused."""
    rest = rest_state(robot)
    qd = np.zeros(robot.n_joints)
    qd[10] = 2.0  # rad/s, twice the planner's default limit, below 1.5 x the hardware limit
    result = tj.plan_trajectory(robot, MotionState(rest.q, qd, np.zeros(robot.n_joints)), *START_GOAL, CONFIG)
    assert result.ok, result.reason
    traj = result.trajectory
    t = np.linspace(0.0, traj.duration, 2001)
    speed = np.abs(traj.spline(t, 1))
    assert speed[:, 10].max() <= 2.0 * (1 + 1e-6)
    others = np.delete(speed, 10, axis=1)
    assert others.max() <= CONFIG.joint_velocity_limit * (1 + 1e-6)
    assert traj.duration < 40.0  # s: this goal's joint-8 turn in a friction-safe shape takes 36 s in all
    qd[10] = 50.0
    refused = tj.plan_trajectory(robot, MotionState(rest.q, qd, np.zeros(robot.n_joints)), *START_GOAL, CONFIG)
    assert not refused.ok and refused.reason_code == "bad_input" and "too fast" in refused.reason
    qd[10] = np.nan
    refused = tj.plan_trajectory(robot, MotionState(rest.q, qd, np.zeros(robot.n_joints)), *START_GOAL, CONFIG)
    assert not refused.ok and refused.reason_code == "bad_input"


def test_velocity_limit_above_the_robots_is_refused(robot, start):
    result = tj.plan_trajectory(robot, start, *START_GOAL, tj.TrajectoryConfig(joint_velocity_limit=10.0))
    assert not result.ok and result.reason_code == "bad_input" and "robot.yaml" in result.reason


def test_trajectory_command_prints_the_node_core_result_as_json(tmp_path):
    """``snake-head trajectory`` from rest: the joint-space fallback for GOAL_B, the head path
    for START_GOAL; a start-state file; a refused goal exits 1 with one line."""
    import json

    def run(*args):
        return subprocess.run([sys.executable, "-m", "snake_head_sim.cli.main", "trajectory", *args],
                              capture_output=True, text=True, timeout=120)

    res = run("--position", *map(str, GOAL_B[0]), "--tangent", *map(str, GOAL_B[1]), "--json", "--points")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["status"] == "ok" and out["reason_code"] == "" and out["motion"] == "joint_space"
    assert out["head_position_error"] <= 1e-3 and out["points"][-1]["t"] == pytest.approx(out["duration"])
    robot = load_robot()
    q_end = np.array(out["points"][-1]["q"])
    assert np.linalg.norm(chain_points(robot, q_end)[-1] - GOAL_B[0]) <= 1e-3 + 1e-9
    start = tmp_path / "start.json"
    start.write_text(json.dumps({"q": out["points"][-1]["q"]}))
    res = run("--position", *map(str, START_GOAL[0]), "--tangent", *map(str, START_GOAL[1]), "--from", str(start),
              "--json")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["motion"] in ("head_path", "joint_space")
    res = run("--position", "2", "0", "0.3", "--tangent", "1", "0", "0")
    assert res.returncode == 1 and len(res.stderr.strip().splitlines()) == 1 and "unreachable" in res.stderr
    bad = tmp_path / "bad.json"
    bad.write_text('{"q": [1, 2]}')
    res = run("--position", *map(str, START_GOAL[0]), "--tangent", *map(str, START_GOAL[1]), "--from", str(bad))
    assert res.returncode == 1 and "16 finite numbers" in res.stderr and len(res.stderr.strip().splitlines()) == 1


def test_a_measured_start_sunk_into_the_ground_is_planned_from_and_never_sinks_deeper(robot):
    """The sim's contacts sink ~0.5 mm under load: a measured start whose upper part lies that
    far below the ground (here joint 9 pitched down a little from rest) is planned from, and the
    motion goes no deeper than the start (plus the graze) at any sample."""
    from snake_head_planner.judge.acceptance import start_penetration
    from snake_head_planner.judge.validity import link_ground_clearance

    q = rest_state(robot).q.copy()
    q[8] = -0.001  # rad: links 10..17 tilt into the ground about joint 9
    acceptance = CONFIG.acceptance(robot)
    depth = -link_ground_clearance(robot, link_frames(robot, q))[robot.n_base_links:].min()
    assert 3e-4 < depth < 3e-3
    assert start_penetration(acceptance, q) == pytest.approx(depth - acceptance.ground_graze)
    result = tj.plan_trajectory(robot, MotionState.at_rest(q), *START_GOAL, CONFIG, acceptance=acceptance)
    assert result.ok, result.reason
    t = np.linspace(0.0, result.trajectory.duration, 300)
    lowest = link_ground_clearance(robot, link_frames(robot, result.trajectory.spline(t)))[:, robot.n_base_links:].min()
    assert lowest >= -depth - 1e-9


def test_a_core_failure_in_a_keyframe_is_a_refusal_not_an_exception(robot, monkeypatch):
    # head_path.plan_keyframe promises not to raise: a ValueError of the planning core becomes
    # a core_error plan saying what failed
    from snake_head_planner.model.reasons import ReasonCode
    from snake_head_planner.motion import head_path

    def broken(*_args, **_kwargs):
        raise ValueError("no root of Eq. (16)")

    monkeypatch.setattr(head_path, "plan_head_pose", broken)
    plan = head_path.plan_keyframe(robot, [-0.1, 0.1, 0.45], [0.0, 1.0, 1.0], CONFIG.plan_options, None, None,
                                   CONFIG.acceptance(robot))
    assert not plan.ok and plan.reason_code == ReasonCode.CORE_ERROR
    assert plan.reason == "planning core failed: no root of Eq. (16)"


def test_a_start_nearer_a_sphere_than_the_clearance_may_move_but_never_nearer(robot, start):
    """The sim tracks a plan with an error, so the robot can stand nearer a sphere than the
    clearance (obstacle_clearance + tracking_allowance) the plan kept: a motion from there is
    planned (it was refused at t = 0, the one away included), and no sample of it, densely,
    comes nearer than the start; a goal nearer the sphere is still refused."""
    acceptance = CONFIG.acceptance(robot)
    tip = chain_points(robot, start.q)[-1]
    ahead = np.array(START_GOAL[1]) / np.linalg.norm(START_GOAL[1])  # the head's own tangent

    def sphere(s):
        return np.array([[*(tip + ahead * s), 0.03]])

    s = 0.1 - (float(acceptance.d_min(link_frames(robot, start.q), sphere(0.1))) - 1e-3)  # d_min 1 mm at the start
    d_start = float(acceptance.d_min(link_frames(robot, start.q), sphere(s)))
    assert d_start == pytest.approx(1e-3, abs=1e-9) and d_start < acceptance.obstacle_clearance
    away = tj.plan_trajectory(robot, start, *GOAL_C, CONFIG, obstacles=sphere(s))
    assert away.ok, away.reason
    t = np.linspace(0.0, away.trajectory.duration, 400)
    assert float(acceptance.d_min(link_frames(robot, away.trajectory.spline(t)), sphere(s)).min()) >= d_start - 1e-6
    nearer = tj.plan_trajectory(robot, start, (tip + ahead * 5e-4).tolist(), START_GOAL[1], CONFIG,
                                obstacles=sphere(s))
    assert not nearer.ok and nearer.reason_code in ("obstacle", "no_path"), nearer.reason
