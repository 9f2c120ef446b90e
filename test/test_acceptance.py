"""The acceptance object: one definition of every tolerance and margin, read by the planner,
the avoidance and the sim; verdicts with typed reason codes; states, motions, spheres."""

from __future__ import annotations

import json

import numpy as np
import pytest

from snake_head_planner.judge.acceptance import Acceptance
from snake_head_planner.judge.clearance import Sphere
from snake_head_planner.judge.stability import static_stability
from snake_head_planner.judge.validity import link_ground_clearance
from snake_head_planner.model import tolerances
from snake_head_planner.model.kinematics import chain_points, link_frames
from snake_head_planner.model.reasons import ReasonCode
from snake_head_planner.motion import trajectory as tj
from snake_head_planner.motion.plan import plan_head_pose, plan_to_dict

RAISED = ([-0.1, 0.1, 0.45], [0.0, 1.0, 1.0])  # a statically valid head pose


@pytest.fixture(scope="module")
def acceptance(robot):
    return Acceptance(robot)


@pytest.fixture(scope="module")
def raised_q(robot, acceptance):
    plan = plan_head_pose(robot, *RAISED, acceptance=acceptance)
    assert plan.ok, plan.reason
    return plan.q


# ---- one definition -----------------------------------------------------------------------------


def test_every_tolerance_is_exposed_once_and_read_by_planner_avoidance_and_sim(robot):
    """The acceptance exposes each tolerance; the sim, the trajectory and the avoidance read the
    same objects' values instead of their own copies."""
    from snake_head_sim.core.simulation import Simulation

    acc = Acceptance(robot)
    names = acc.tolerances()
    assert names["joint_limit_tol"] == tolerances.JOINT_LIMIT_TOL
    assert names["contact_tol"] == tolerances.CONTACT_TOL
    assert names["ground_graze"] == tolerances.GROUND_GRAZE
    assert names["contact_height"] == tolerances.CONTACT_HEIGHT
    assert names["tolerance_length"] == tolerances.TOLERANCE_LENGTH
    # the trajectory's acceptance: its zmp_margin is the keyframes' CoM margin too
    # and its obstacle clearance keeps the tracking allowance on top of the setting
    config = tj.TrajectoryConfig(zmp_margin=0.007, obstacle_clearance=0.002, tracking_allowance=0.0015)
    t_acc = config.acceptance(robot)
    assert (t_acc.com_margin, t_acc.zmp_margin, t_acc.obstacle_clearance) == (0.007, 0.007, 0.0035)
    assert t_acc.tolerances()["joint_limit_tol"] == names["joint_limit_tol"]
    # the sim judges trajectories and spheres with an acceptance of its own robot
    from snake_head_sim.node.sim_params import load_defaults, node_config

    cfg = node_config(load_defaults())
    with Simulation(robot, cfg.sim) as sim:
        assert isinstance(sim.acceptance, Acceptance)
        assert sim.acceptance.tolerances() == Acceptance(robot).tolerances()


def test_margins_are_validated_and_copies_share_the_model(robot, acceptance):
    other = acceptance.with_margins(com_margin=0.01)
    assert other.model is acceptance.model and other.com_margin == 0.01 and acceptance.com_margin == 0.0
    with pytest.raises(ValueError, match="com_margin"):
        Acceptance(robot, com_margin=float("nan"))
    with pytest.raises(ValueError, match="unknown margins"):
        acceptance.with_margins(clearance=1.0)


def test_reason_codes_are_strings_in_json():
    assert json.dumps({"reason_code": ReasonCode.OBSTACLE}) == '{"reason_code": "obstacle"}'
    assert ReasonCode("unstable") is ReasonCode.UNSTABLE and ReasonCode.OK == ""
    assert {c.value for c in ReasonCode} >= {"bad_input", "no_root", "unreachable", "joint_limits", "self_collision",
                                              "ground", "unstable", "obstacle", "head_unreachable", "no_path"}


# ---- states -------------------------------------------------------------------------------------


def test_a_valid_state_carries_its_numbers(robot, acceptance, raised_q):
    v = acceptance.state(raised_q)
    assert v.ok and v.code is ReasonCode.OK and v.message == ""
    # the numbers, against independent computations
    assert v.values["com_margin"] == pytest.approx(static_stability(robot, raised_q).margin, abs=1e-12)
    ground = link_ground_clearance(robot, link_frames(robot, raised_q))[robot.n_base_links:].min()
    assert v.values["upper_min_clearance"] == pytest.approx(ground, abs=1e-12)
    assert acceptance.state_ok(raised_q)


def test_com_margin_decides_between_valid_and_unstable(robot, acceptance, raised_q):
    margin = static_stability(robot, raised_q).margin
    assert margin > 0.0
    strict = acceptance.with_margins(com_margin=margin + 1e-4)
    v = strict.state(raised_q)
    assert v.code is ReasonCode.UNSTABLE and "needs >" in v.message
    assert not strict.state_ok(raised_q)
    assert acceptance.with_margins(com_margin=margin - 1e-4).state(raised_q).ok


def test_joint_limits_ground_and_obstacles_each_get_their_code(robot, acceptance, raised_q):
    q = raised_q.copy()
    q[10] = robot.upper_limits[10] + 0.05
    v = acceptance.state(q)
    assert v.code is ReasonCode.JOINT_LIMITS and "joint_11 exceeds its limit by 0.05 rad" in v.message
    assert not acceptance.state_ok(q)
    # a sphere at the head tip: obstacle, named by its id
    tip = chain_points(robot, raised_q)[-1]
    sphere = Sphere(tip + np.array([0.0, 0.0, 0.06]), 0.04, 7)
    v = acceptance.state(raised_q, [sphere])
    assert v.code is ReasonCode.OBSTACLE and "sphere 7" in v.message and v.values["min_obstacle_distance"] < 0.0
    assert not acceptance.state_ok(raised_q, np.array([[*sphere.centre, sphere.radius]]))
    # the upper part pressed into the ground: bend joint 9 (pitch) down
    q = raised_q.copy()
    q[8] = -0.6
    v = acceptance.state(q)
    assert ReasonCode.GROUND in [c for c, _ in v.reasons] and not acceptance.state_ok(q)


def test_state_ok_agrees_with_state_on_random_configurations(robot, acceptance, raised_q):
    """The cheap path answers as the full check does, valid and refused states alike."""
    rng = np.random.default_rng(3)
    qs = raised_q + rng.normal(0.0, 0.5, (400, robot.n_joints))
    qs[:, : robot.n_base_links] = raised_q[: robot.n_base_links]
    spheres = np.array([[-0.2, 0.05, 0.3, 0.05]])
    full = [acceptance.state(q, spheres) for q in qs]
    assert [acceptance.state_ok(q, spheres) for q in qs] == [v.ok for v in full]
    codes = {v.code for v in full}
    assert {ReasonCode.OK, ReasonCode.OBSTACLE, ReasonCode.UNSTABLE, ReasonCode.JOINT_LIMITS} <= codes


def test_bad_state_input_is_bad_input(acceptance):
    assert acceptance.state(np.full(16, np.nan)).code is ReasonCode.BAD_INPUT
    assert acceptance.state(np.zeros(3)).code is ReasonCode.BAD_INPUT


# ---- spheres and motions ------------------------------------------------------------------------


def test_a_sphere_inside_the_robot_is_refused_for_placement(robot, acceptance, raised_q):
    frames = link_frames(robot, raised_q)
    inside = [{"id": 4, "centre": chain_points(robot, raised_q)[3], "radius": 0.02}]
    v = acceptance.spheres_clear(frames, inside)
    assert v.code is ReasonCode.BAD_INPUT and "sphere 4" in v.message and "inside the robot" in v.message
    assert acceptance.spheres_clear(frames, [{"id": 1, "centre": [2.0, 2.0, 2.0], "radius": 0.1}]).ok


def test_motion_names_the_first_failing_sample(robot, acceptance, raised_q):
    t = np.linspace(0.0, 1.0, 11)
    q = np.tile(raised_q, (11, 1))
    assert acceptance.motion(t, q).ok
    q[6:, 10] = robot.upper_limits[10] + 0.1
    v = acceptance.motion(t, q)
    assert v.code is ReasonCode.JOINT_LIMITS and v.values["t"] == pytest.approx(0.6)


def test_plan_json_carries_the_reason_code(robot, acceptance, raised_q):
    from snake_head_planner.motion.plan import PlanOptions

    point = chain_points(robot, raised_q)[13]  # on the upper part, away from base and goal
    plan = plan_head_pose(robot, *RAISED, PlanOptions(avoid=False), obstacles=[Sphere(point, 0.03, 2)],
                          acceptance=acceptance)
    out = json.loads(json.dumps(plan_to_dict(robot, plan)))
    assert out["status"] == "error" and out["reason_code"] == "obstacle" == plan.reason_code
    assert "sphere 2" in out["reason"] and "avoidance off" in out["reason"]
