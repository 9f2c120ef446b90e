"""The judge (snake_head_planner.judge.kernel, asked through Acceptance): its cheap and explaining paths
agree, every caller's verdict follows it, and every reason code is used."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import snake_head_planner
import snake_head_sim
from snake_head_planner.discretize.discretization import rest_joint_positions
from snake_head_planner.discretize.modified import ModifiedOptions
from snake_head_planner.judge import ground_contact, kernel as judge
from snake_head_planner.judge.acceptance import Acceptance
from snake_head_planner.judge.clearance import Sphere
from snake_head_planner.judge.fast_validity import FastValidity
from snake_head_planner.model.kinematics import link_frames
from snake_head_planner.model.reasons import ReasonCode, Refusal
from snake_head_planner.model.robot import load_robot
from snake_head_planner.motion.joint_space import plan_joint_path
from snake_head_planner.motion.plan import PlanOptions, plan_head_pose, plan_to_dict
from snake_head_planner.motion.reference import validate_points
from snake_head_planner.studies import workspace as ws

RAISED = ([-0.1, 0.1, 0.45], [0.0, 1.0, 1.0])  # a statically valid head pose (test_acceptance)
SPHERES = np.array([[0.15, 0.25, 0.25, 0.05], [-0.25, 0.2, 0.3, 0.04]])  # m, [x, y, z, r]


@pytest.fixture(scope="module")
def robot():
    return load_robot()


@pytest.fixture(scope="module")
def acceptance(robot):
    return Acceptance(robot, com_margin=0.005, obstacle_clearance=0.002)


def _states(robot, rng, n):
    """(n, 16) states: the rest pose and a raised one (a plan's) with their upper joints
    perturbed by 0.02, 0.1 and 0.4 rad (normal), and a fifth uniform within 1.1x the limits —
    valid and refused ones of every kind."""
    raised = plan_head_pose(robot, *RAISED).q
    centres = np.stack((rest_joint_positions(robot), raised))
    nb = robot.n_base_links - 1
    q = centres[rng.integers(0, 2, n)]
    q[:, nb:] += rng.normal(size=(n, robot.n_joints - nb)) * rng.choice([0.02, 0.1, 0.4], size=(n, 1))
    wild = rng.random(n) < 0.2
    q[wild] = rng.uniform(robot.lower_limits, robot.upper_limits, (int(wild.sum()), robot.n_joints)) * 1.1
    return q


def test_cheap_and_explaining_state_paths_agree_on_10000_states(robot, acceptance):
    rng = np.random.default_rng(22)
    q = _states(robot, rng, 10_000)
    cheap = acceptance.fast(motion=False).valid_many(q, SPHERES)
    verdicts = [acceptance.state(row, SPHERES) for row in q]
    explained = np.array([v.ok for v in verdicts])
    np.testing.assert_array_equal(cheap, explained)
    codes = {v.code for v in verdicts}
    assert 0.1 < explained.mean() < 0.9
    assert {ReasonCode.OK, ReasonCode.JOINT_LIMITS, ReasonCode.SELF_COLLISION, ReasonCode.GROUND,
            ReasonCode.UNSTABLE, ReasonCode.OBSTACLE} <= codes
    # the kernel's two paths over the same numbers: the first failure is the explanation's first
    numbers = {name: np.array([v.values[name] for v in verdicts]) for name in judge.NUMBERS.values()}
    first = judge.first_failure(numbers, acceptance.thresholds())
    every = judge.failures(numbers, acceptance.thresholds())
    assert list(first) == [v.code for v in verdicts]
    for code, fails in every.items():
        np.testing.assert_array_equal(fails, [code in [c for c, _ in v.reasons] for v in verdicts])


def test_cheap_and_explaining_motion_paths_agree_on_12000_states(robot, acceptance):
    """A motion's states by the cheap path (its states batched, the CoM not judged, the ground
    grazed as a motion may), its drag and the base's slip, against Acceptance.motion, on 400
    motions of 30 samples."""
    rng = np.random.default_rng(23)
    cheap = FastValidity(robot, com_margin=-1.0, ground_tolerance=acceptance.ground_graze,
                         obstacle_clearance=acceptance.obstacle_clearance)
    a, b = _states(robot, rng, 400), _states(robot, rng, 400)
    t = np.linspace(0.0, 1.0, 30)
    agree = []
    for qa, qb in zip(a, b):
        q = qa + (qb - qa) * t[:, None]
        dragged = ground_contact.slides(robot, q, link_frames(robot, q)) is not None \
            or acceptance.slip(q)[0] is not None
        fast_ok = bool(cheap.valid_many(q, SPHERES).all()) and not dragged
        agree.append((fast_ok, acceptance.motion(t, q, SPHERES).ok))
    agree = np.array(agree)
    np.testing.assert_array_equal(agree[:, 0], agree[:, 1])
    assert 0.05 < agree[:, 1].mean() < 0.95


def test_first_failure_stops_at_the_first_condition():
    numbers = {"min_obstacle_distance": np.array([1.0, -1.0, 1.0, 1.0]),
               "max_limit_violation": np.array([0.0, 1.0, 1.0, 0.0]),
               "com_margin": np.array([0.1, -1.0, -1.0, -1.0])}
    th = {"obstacle_clearance": 0.0, "joint_limit_tol": 1e-9, "self_tol": 1e-9, "ground_tol": 1e-9, "com_margin": 0.0}
    assert list(judge.first_failure(numbers, th)) == [ReasonCode.OK, ReasonCode.OBSTACLE, ReasonCode.JOINT_LIMITS,
                                                      ReasonCode.UNSTABLE]
    every = judge.failures(numbers, th)
    assert list(every) == [ReasonCode.OBSTACLE, ReasonCode.JOINT_LIMITS, ReasonCode.UNSTABLE]
    np.testing.assert_array_equal(every[ReasonCode.UNSTABLE], [False, True, True, True])


# ---- every caller asks the judge: replace one comparison of the kernel and watch the verdict ----

def _refuse_every(monkeypatch, name):
    monkeypatch.setattr(judge, name, lambda value, *args, **kwargs: np.zeros(np.shape(value), dtype=bool))


def _accept_every(monkeypatch, name):
    monkeypatch.setattr(judge, name, lambda value, *args, **kwargs: np.ones(np.shape(value), dtype=bool))


@pytest.fixture(scope="module")
def goal():
    return np.array(RAISED[0]), np.array(RAISED[1])


def test_the_plan_facade_follows_the_judge(robot, goal, monkeypatch):
    plan = plan_head_pose(robot, *goal)
    assert plan.ok and plan_to_dict(robot, plan)["valid"] is True
    _refuse_every(monkeypatch, "limits_ok")
    refused = plan_head_pose(robot, *goal)
    out = plan_to_dict(robot, refused)
    assert refused.reason_code is ReasonCode.JOINT_LIMITS and out["status"] == "error" and out["valid"] is False


def test_a_refused_plan_never_says_valid(robot, goal, monkeypatch):
    """The head pose is the judge's too: a plan refused for it alone is not valid."""
    monkeypatch.setattr(judge, "head_ok", lambda *args: False)
    options = PlanOptions(modified=ModifiedOptions(head_constraint=True))
    plan = plan_head_pose(robot, *goal, options)
    out = plan_to_dict(robot, plan)
    assert plan.reason_code is ReasonCode.HEAD_UNREACHABLE and out["valid"] is False
    assert out["reason"].startswith("the chain cannot put the head on the goal pose")


def test_the_avoidance_follows_the_judge(robot, goal, monkeypatch):
    """A sphere on the curve: the avoidance reshapes it; with every support margin refused it
    never accepts a reshaped chain."""
    plain = plan_head_pose(robot, *goal)
    sphere = [Sphere(tuple(plain.link_points[12] + np.array([0.0, 0.0, 0.04])), 0.03, 1)]
    avoided = plan_head_pose(robot, *goal, obstacles=sphere)
    assert avoided.ok and avoided.avoidance.success and avoided.avoidance.degree > 4
    _refuse_every(monkeypatch, "support_ok")
    refused = plan_head_pose(robot, *goal, obstacles=sphere)
    assert not refused.avoidance.success and "support polygon" in refused.avoidance.message


def test_the_workspace_study_follows_the_judge(robot, monkeypatch):
    cols = ws.workspace_chunk(robot, 50, 4, np.arange(200))
    assert cols["valid_full"].any() and cols["limits_ok"][cols["status"] == 0].any()
    _refuse_every(monkeypatch, "limits_ok")
    refused = ws.workspace_chunk(robot, 50, 4, np.arange(200))
    assert not refused["limits_ok"].any() and not refused["valid_full"].any()


def test_the_joint_space_planner_follows_the_judge(robot, monkeypatch):
    acceptance = Acceptance(robot)
    rest = rest_joint_positions(robot)
    goal_q = rest.copy()
    goal_q[14] = 0.3  # joint_15 (pitch) lifts links 16-17
    check = acceptance.fast(motion=True)
    path, info = plan_joint_path(robot, rest, goal_q, check.is_valid, planning_work=2000)
    assert path is not None and info.ok
    _refuse_every(monkeypatch, "limits_ok")
    path, info = plan_joint_path(robot, rest, goal_q, acceptance.fast(motion=True).is_valid, planning_work=2000)
    assert path is None and not info.ok and "start" in info.reason


def test_the_sims_trajectory_gate_follows_the_judge(robot, monkeypatch):
    names = list(robot.joint_names)
    rest = rest_joint_positions(robot)
    limits = (robot.lower_limits, robot.upper_limits)
    outside = rest.copy()
    outside[10] = robot.upper_limits[10] + 0.1
    with pytest.raises(Refusal, match="outside the joint limits") as info:
        validate_points(names, names, np.array([1.0]), outside[None], None, None, limits)
    assert info.value.code is ReasonCode.JOINT_LIMITS
    _accept_every(monkeypatch, "limits_ok")
    assert validate_points(names, names, np.array([1.0]), outside[None], None, None, limits) == 0.0
    _refuse_every(monkeypatch, "limits_ok")
    with pytest.raises(Refusal) as info:
        validate_points(names, names, np.array([1.0]), rest[None], None, None, limits)
    assert info.value.code is ReasonCode.JOINT_LIMITS


def test_the_sims_gate_codes_every_refusal(robot):
    names = list(robot.joint_names)
    rest = rest_joint_positions(robot)[None]
    with pytest.raises(Refusal) as info:
        validate_points(names, names[:1] * 2, np.array([1.0]), rest[:, :2], None, None)
    assert info.value.code is ReasonCode.BAD_INPUT and isinstance(info.value, ValueError)
    with pytest.raises(Refusal) as info:
        validate_points(names, names, np.array([1.0]), rest, None, None, origin=0.0, now=5.0)
    assert info.value.code is ReasonCode.TIMING


def test_state_and_motion_answer_bad_input_alike(robot, acceptance):
    bad = np.full(robot.n_joints, np.nan)
    assert acceptance.state(bad).code is ReasonCode.BAD_INPUT
    assert acceptance.motion(np.zeros(1), bad[None]).code is ReasonCode.BAD_INPUT
    assert acceptance.motion(np.zeros(2), np.zeros((1, robot.n_joints))).code is ReasonCode.BAD_INPUT


def test_every_reason_code_is_used():
    """Each ReasonCode member is given by name somewhere in the product (not only declared)."""
    text = ""
    for package in (snake_head_planner, snake_head_sim):
        for path in Path(package.__file__).parent.rglob("*.py"):
            if path.name != "reasons.py":
                text += path.read_text(encoding="utf-8")
    used = set(re.findall(r"ReasonCode\.([A-Z_]+)", text))
    unused = [m.name for m in ReasonCode if m is not ReasonCode.OK and m.name not in used]
    assert not unused, f"reason codes never given: {unused}"
