"""No reachable head pose refused: the planner's ``head_unreachable`` against an independent IK.

The IK here has its own forward kinematics (scipy rotations, the lengths, axes, limits and
tail pose read from config/robot.yaml by this file) and its own least-squares fit over
joint_8 .. joint_16 from many seeded starts, the base joints as the plan put them on their arc.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from snake_head_planner.curves.backbone import base_arc
from snake_head_planner.discretize.discretization import discretization_error, sample_backbone
from snake_head_planner.discretize.head_search import _HeadResidual, head_out_of_reach, head_pose_ik, search_head_pose
from snake_head_planner.discretize.modified import ModifiedOptions
from snake_head_planner.model.kinematics import link_frames
from snake_head_planner.motion.plan import PlanOptions, plan_head_pose

ROBOT_YAML = Path(__file__).resolve().parent.parent / "config" / "robot.yaml"
HEAD = PlanOptions(modified=ModifiedOptions(head_constraint=True))  # 1 mm / 2 deg, as the CLI and node plan
REACH_TIP, REACH_ANGLE = 0.9e-3, math.radians(1.8)  # reachable with a margin under the tolerances
PLANNED_TIP, PLANNED_ANGLE = 1e-3, math.radians(2.0)
IK_STARTS = 20


class IndependentChain:
    """Forward kinematics of the chain from config/robot.yaml alone: link i+1's frame is link
    i's moved l_i along its x axis and turned q_i about the joint's axis (pitch / yaw in turn)."""

    def __init__(self, path: Path = ROBOT_YAML) -> None:
        doc = yaml.safe_load(path.read_text())
        r, base = doc["robot"], doc["base"]
        self.lengths = np.array(r["link_lengths"], dtype=float)
        types = [r["joint_types"][i % len(r["joint_types"])] for i in range(r["modules"])]
        self.axes = np.array([r["axes"][t] for t in types], dtype=float)
        self.limit = math.radians(r["joint_limit_deg"])
        self.n_base = int(r["base_links"])
        self.tail = np.array(base["tail_position"], dtype=float)
        self.tail_rot = Rotation.from_euler("z", base["tail_link_heading_deg"], degrees=True).as_matrix()

    def joints(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(17, 3) tail tip and joints 1..16 in the world frame, and the head link's (3, 3)
        rotation, for joint angles q (16,)."""
        turns = Rotation.from_rotvec(self.axes * np.asarray(q, dtype=float)[:, None]).as_matrix()
        rot, points = self.tail_rot, [self.tail.copy()]
        for length, turn in zip(self.lengths[:-1], turns):
            points.append(points[-1] + length * rot[:, 0])
            rot = rot @ turn
        return np.array(points), rot

    def head(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(head tip, head link axis) in the world frame for joint angles q (16,)."""
        points, rot = self.joints(q)
        return points[-1] + self.lengths[-1] * rot[:, 0], rot[:, 0]

    def misses(self, q: np.ndarray, goal: np.ndarray, tangent: np.ndarray) -> tuple[float, float]:
        tip, x = self.head(q)
        return float(np.linalg.norm(tip - goal)), math.acos(float(np.clip(x @ tangent, -1.0, 1.0)))

    def reach(self, q_base: np.ndarray, goal: np.ndarray, tangent: np.ndarray, seed: int,
              starts: int = IK_STARTS) -> tuple[float, float]:
        """Best (tip m, angle rad) of bounded fits of joint_8..16 from ``starts`` random starts;
        stops at the first within REACH_TIP / REACH_ANGLE."""
        rng = np.random.default_rng(seed)
        upper = slice(self.n_base - 1, None)

        def residual(x):
            q = q_base.copy()
            q[upper] = x
            tip, axis = self.head(q)
            return np.concatenate((tip - goal, self.lengths[-1] * (axis - tangent)))

        best = (math.inf, math.inf)
        n = q_base[upper].size
        for _ in range(starts):
            x = least_squares(residual, rng.uniform(-self.limit, self.limit, n),
                              bounds=(-self.limit, self.limit)).x
            q = q_base.copy()
            q[upper] = x
            miss = self.misses(q, goal, tangent)
            if miss[0] <= REACH_TIP and miss[1] <= REACH_ANGLE:
                return miss
            best = min(best, miss)
        return best


@pytest.fixture(scope="module")
def chain():
    return IndependentChain()


def seeded_goals(robot, seed: int, n: int):
    """Head tip 0.15-0.65 m from P0 in the upper half space, random unit tangents."""
    rng = np.random.default_rng(seed)
    p0 = base_arc(robot).end
    rho = rng.uniform(0.15, 0.65, n)
    az = rng.uniform(0, 2 * math.pi, n)
    el = rng.uniform(0.05, math.pi / 2, n)
    goals = p0 + rho[:, None] * np.stack((np.cos(az) * np.cos(el), np.sin(az) * np.cos(el), np.sin(el)), axis=1)
    tangents = rng.normal(size=(n, 3))
    return list(zip(goals, tangents / np.linalg.norm(tangents, axis=1, keepdims=True)))


@pytest.fixture(scope="module")
def planned(robot):
    """(goal, tangent, plan) of a seeded set on which the curve fit alone misses 7 heads, 2 of
    them reachable (refused head_unreachable without the search of the head pose)."""
    return [(g, t, plan_head_pose(robot, g, t, HEAD)) for g, t in seeded_goals(robot, 4, 30)]


def test_no_goal_the_independent_ik_reaches_is_refused_head_unreachable(chain, planned):
    refused = [(i, g, t, p) for i, (g, t, p) in enumerate(planned) if p.reason_code == "head_unreachable"]
    reached = []
    for i, g, t, p in refused:
        tip, angle = chain.reach(np.asarray(p.q), g, t, seed=i)
        if tip <= REACH_TIP and angle <= REACH_ANGLE:
            reached.append((i, p.head_error, tip))
    assert not reached, f"refused head_unreachable, reached by the independent IK: {reached}"


def test_planned_heads_meet_the_tolerance_measured_independently(chain, planned):
    ok = [(g, t, p) for g, t, p in planned if p.ok]
    assert len(ok) >= 10
    for g, t, p in ok:
        q = np.asarray(p.q)
        assert np.all(np.abs(q) <= chain.limit + 1e-9)
        tip, angle = chain.misses(q, g, t)
        assert tip <= PLANNED_TIP + 1e-9 and angle <= PLANNED_ANGLE + 1e-9


def test_searched_goals_reach_the_head_or_say_how_close_the_search_came(chain, planned):
    """The goals whose curve fit missed the head: the search either planned them within the
    tolerance (the judge then decides on their other merits) or reports its closest miss,
    which no independent start beats below the reach tolerance."""
    searched = [(g, t, p) for g, t, p in planned if p.modified is not None and p.modified.head_search is not None]
    assert searched, "the seeded set has no goal whose curve fit missed the head"
    rescued = [p for _, _, p in searched if p.modified.head_met]
    assert rescued, "the search put no missed head on its goal"
    for g, t, p in searched:
        tip, angle = chain.misses(np.asarray(p.q), g, t)
        if p.modified.head_met:
            assert p.reason_code != "head_unreachable"
            assert tip <= PLANNED_TIP + 1e-9 and angle <= PLANNED_ANGLE + 1e-9
            assert p.modified.first_link == 9  # every upper joint moved
        else:
            assert p.reason_code == "head_unreachable"
            assert p.modified.head_search.tip_error > PLANNED_TIP or p.modified.head_search.angle_error > PLANNED_ANGLE


def test_the_search_keeps_the_least_e_nm_of_its_solutions(robot, planned):
    """Among the head-meeting configurations the search found, the plan has the least E_nm:
    each solution's own Eq. (17) error (knots at the chain's arc lengths) is no smaller."""
    checked = 0
    for g, t, p in planned:
        m = p.modified
        if m is None or m.head_search is None or not m.head_met:
            continue
        samples = sample_backbone(robot, p.backbone)
        for q in m.head_search.solutions:
            assert m.error_stm <= discretization_error(robot, samples, link_frames(robot, q)) + 1e-12
        checked += 1
    assert checked


def test_a_pose_beyond_the_upper_links_is_refused_without_a_fit(robot, chain):
    """The wrist (goal − l_17 r_a) farther from P0 than links 9..16 can stretch: no IK runs."""
    q0 = np.asarray(plan_head_pose(robot, [-0.3, -0.2, 0.35], [-1, 0, 0]).q)
    p0 = chain.joints(q0)[0][chain.n_base]  # joint_8, where link 9 starts
    up = np.array([0.0, 0.0, 1.0])
    stretch = chain.lengths[chain.n_base:-1].sum()
    goal = p0 + up * (stretch + chain.lengths[-1] - 0.01)  # the tip within 1 cm of full reach ...
    tangent = -up  # ... the head pointing back down: the wrist 9.2 - 1 cm beyond
    assert head_out_of_reach(robot, q0, goal, tangent, 1e-3, math.radians(2.0)) == pytest.approx(
        2 * chain.lengths[-1] - 0.01 - 1e-3 - 2 * chain.lengths[-1] * math.sin(math.radians(1.0)), abs=1e-9)
    search = search_head_pose(robot, q0, goal, tangent, 1e-3, math.radians(2.0))
    assert search.starts == 0 and not search.reached
    plan = plan_head_pose(robot, goal, tangent, HEAD)
    assert not plan.ok
    if plan.modified is not None and plan.modified.head_search is not None:
        assert plan.modified.head_search.starts == 0


def test_a_goal_beyond_the_chain_is_refused_before_any_fit(robot):
    p0 = base_arc(robot).end
    plan = plan_head_pose(robot, p0 + [0.0, 0.0, robot.total_length], [0, 0, 1], HEAD)
    assert plan.reason_code == "unreachable" and plan.modified is None


def test_head_pose_ik_reaches_a_pose_the_chain_takes(robot, chain):
    """Poses of random upper joints (independent FK) are reached within a micrometre."""
    rng = np.random.default_rng(5)
    q_base = np.asarray(plan_head_pose(robot, [-0.3, -0.2, 0.35], [-1, 0, 0]).q)
    for _ in range(5):
        q = q_base.copy()
        q[7:] = rng.uniform(-0.8 * chain.limit, 0.8 * chain.limit, 9)
        goal, tangent = chain.head(q)
        search = search_head_pose(robot, q_base, goal, tangent, 1e-6, 1e-6, max_solutions=1)
        assert search.reached
        tip, angle = chain.misses(search.solutions[0], goal, tangent)
        assert tip <= 1e-6 and angle <= 1e-6
        assert np.all(np.abs(search.solutions[0]) <= chain.limit + 1e-12)
        np.testing.assert_array_equal(search.solutions[0][:7], q_base[:7])


def test_head_residual_jacobian_matches_finite_differences(robot):
    rng = np.random.default_rng(2)
    q_base = rng.uniform(-1, 1, 16)
    problem = _HeadResidual(robot, q_base, np.array([0.1, 0.2, 0.3]), np.array([0.0, 0.6, 0.8]))
    x = rng.uniform(-1.5, 1.5, 9)
    _, jac = problem(x)
    h = 1e-6
    numeric = np.stack([(problem(x + h * e)[0] - problem(x - h * e)[0]) / (2 * h) for e in np.eye(9)], axis=1)
    np.testing.assert_allclose(jac, numeric, atol=1e-8)


def test_head_pose_ik_stays_within_the_limits_from_any_start(robot, chain):
    q_base = np.zeros(16)
    q, _, _ = head_pose_ik(robot, q_base, np.array([0.0, 2.0, 0.0]), np.array([0.0, 1.0, 0.0]),
                           np.full(9, 5.0))  # a start far outside the limits, a goal out of reach
    assert np.all(np.abs(q) <= chain.limit + 1e-12)
