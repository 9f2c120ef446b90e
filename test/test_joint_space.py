"""Joint-space planning with OMPL from the rest pose to goals the head path refuses.

The paths are judged by the full validity check (validity.check_configuration, FCL and the
hull), not by the fast check the planner used, at every waypoint and half-way between the
states the planner checked along each segment.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from snake_head_planner.judge import validity
from snake_head_planner.judge.fast_validity import FastValidity
from snake_head_planner.judge.joint_checks import (
    TIME,
    WORK,
    Budget,
    Guarded,
    MotionChecks,
    default_moving_joints,
    motion_checks,
    motion_step,
    segment_valid,
)
from snake_head_planner.model.kinematics import chain_points
from snake_head_planner.motion.joint_space import DEFAULT_RESOLUTION, plan_joint_motion, plan_joint_path
from snake_head_planner.motion.plan import plan_head_pose
from snake_head_planner.motion.trajectory import TrajectoryConfig, plan_trajectory, rest_state

COM_MARGIN = 0.005  # m, the planner node's zmp_margin
# Goals (head tip m, tangent) statically valid by plan_head_pose whose straight head path from
# rest is refused as unstable (from rest, both go through the lift of the flat upper part).
GOALS = {
    "straight": ([-0.6049, 0.0409, 0.291], [-0.6443, -0.3762, -0.6659]),
    "rrt": ([-0.7486, -0.184, 0.1778], [-0.6243, -0.7809, 0.0192]),
}


@pytest.fixture(scope="module")
def checker(robot):
    return FastValidity(robot, com_margin=COM_MARGIN)


@pytest.fixture(scope="module")
def checks(robot):
    return motion_checks(TrajectoryConfig().acceptance(robot))


def _assert_drags_nothing(robot, path, step):
    """Independently of ground_contact: every chain point from joint 10 to the head tip that
    lies within 5 mm of the base plane at two consecutive states (every ``step`` rad) moves
    less than 1 mm along the ground over such a stretch."""
    dense = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        count = max(1, math.ceil(np.linalg.norm(b - a) / step))
        dense.append(a + (b - a) * (np.arange(1, count + 1)[:, None] / count))
    q = np.concatenate(dense)
    pts = np.array([chain_points(robot, row) for row in q])[:, robot.n_base_links + 2 :]
    slide = np.zeros(pts.shape[1])
    for i in range(1, len(q)):
        rest = (pts[i - 1, :, 2] <= 0.005) & (pts[i, :, 2] <= 0.005)
        slide = np.where(rest, slide + np.linalg.norm(pts[i, :, :2] - pts[i - 1, :, :2], axis=1), 0.0)
        assert slide.max() <= 1e-3, (i, slide.max())
    return q


def _full_ok(robot, model, q):
    v = validity.check_configuration(robot, q, model=model)
    return v.valid and v.stability.margin > COM_MARGIN, v.reasons


def _assert_dense_valid(robot, path, step):
    model = validity.SelfCollisionModel(robot)
    for q in path:
        ok, why = _full_ok(robot, model, q)
        assert ok, why
    checked = 0
    for a, b in zip(path[:-1], path[1:]):
        count = max(1, math.ceil(np.linalg.norm(b - a) / step))
        for u in (np.arange(count) + 0.5) / count:  # half-way between the planner's checks
            ok, why = _full_ok(robot, model, a + u * (b - a))
            assert ok, (u, why)
            checked += 1
    return checked


@pytest.mark.parametrize("name", sorted(GOALS))
def test_path_from_rest_to_a_goal_the_head_path_refuses(robot, checks, name):
    position, tangent = GOALS[name]
    rest = rest_state(robot)
    head_only = TrajectoryConfig(joint_space=False)  # the paper's head path alone
    head = plan_trajectory(robot, rest, position, tangent, head_only)
    assert head.reason_code in ("unstable", "ground"), head.reason  # tips over, or drags the flat part
    goal = plan_head_pose(robot, position, tangent)
    assert goal.ok
    path, info = plan_joint_motion(robot, rest.q, goal.q, checks, planning_time=30.0, seed=1)
    assert info.ok, info.reason
    assert np.array_equal(path[0], rest.q) and np.array_equal(path[-1], goal.q)
    assert np.allclose(path[:, :7], rest.q[:7], atol=1e-9)  # the base stays on its arc
    assert info.length == pytest.approx(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    # the head ends where plan_head_pose put it
    assert np.allclose(chain_points(robot, path[-1])[-1], goal.link_points[-1], atol=1e-12)
    assert _assert_dense_valid(robot, path, info.step) > 100
    # the flat upper part is lifted, not swung along the ground: no resting point is dragged,
    # and at some state everything beyond joint 9 is in the air
    dense = _assert_drags_nothing(robot, path, info.step)
    heights = np.array([chain_points(robot, row)[robot.n_base_links + 2 :, 2] for row in dense])
    assert heights[0].max() < 1e-9 and (heights.min(axis=1) > 0.005).any()


def test_a_yaw_swing_of_the_flat_upper_part_is_refused_as_a_drag(robot):
    """A tempting motion from rest: the yaw joints swing the upper part on the
    ground (it slides the sim's base 0.3 m). The acceptance refuses it, naming the point."""
    from snake_head_planner.motion.trajectory import TrajectoryConfig as Config

    acceptance = Config().acceptance(robot)
    rest = rest_state(robot).q
    swung = rest.copy()
    swung[9] = 0.3  # joint_10 (yaw) turns links 11-17 on the ground
    q = rest + np.linspace(0.0, 1.0, 50)[:, None] * (swung - rest)
    verdict = acceptance.motion(np.linspace(0.0, 1.0, 50), q)
    assert verdict.code == "ground" and "dragged" in verdict.message, verdict.message
    # the worst point, the head tip, moves on an arc of 0.3 rad about joint 10
    reach = np.linalg.norm(chain_points(robot, rest)[-1] - chain_points(robot, rest)[10])
    assert verdict.values["slide"] == pytest.approx(0.3 * reach, rel=1e-3)
    lifted = rest.copy()
    lifted[14] = 0.3  # joint_15 (pitch) lifts links 16-17: a pivot, not a drag
    q = rest + np.linspace(0.0, 1.0, 50)[:, None] * (lifted - rest)
    assert acceptance.motion(np.linspace(0.0, 1.0, 50), q).ok


def test_same_seed_same_path(robot, checks):
    position, tangent = GOALS["rrt"]
    goal = plan_head_pose(robot, position, tangent)
    rest = rest_state(robot)
    a, _ = plan_joint_motion(robot, rest.q, goal.q, checks, planning_time=30.0, seed=1)
    b, _ = plan_joint_motion(robot, rest.q, goal.q, checks, planning_time=30.0, seed=1)
    assert a is not None and np.array_equal(a, b)


def test_no_path_within_a_tiny_time_cap(robot, checker):
    # Straight from rest in nine joints: the straight segment lifts the flat upper part (unstable)
    # and RRTConnect cannot cross the slab of stable flat states in a millisecond.
    position, tangent = GOALS["straight"]
    goal = plan_head_pose(robot, position, tangent)
    path, info = plan_joint_path(robot, rest_state(robot).q, goal.q, checker.is_valid, planning_time=1e-3, seed=1)
    assert path is None
    assert info.status == "no_path" and info.exhausted == TIME
    assert info.reason.startswith("no joint-space path found: the planning_time safety cap of 0.001 s ran out after ")
    assert f"after {info.validity_checks} of planning_work = " in info.reason


def test_the_work_budget_ends_a_search_at_the_same_check_every_time(robot, checker):
    """The same goal without a path (see above) and the same seed: the search stops on its work
    budget, one RRTConnect iteration past it at most, at the same state check each time."""
    position, tangent = GOALS["straight"]
    goal = plan_head_pose(robot, position, tangent)
    runs = [plan_joint_path(robot, rest_state(robot).q, goal.q, checker.is_valid, planning_time=120.0, seed=3,
                            planning_work=3000) for _ in range(2)]
    (path_a, a), (path_b, b) = runs
    assert path_a is None and path_b is None
    assert a.status == b.status == "no_path" and a.exhausted == b.exhausted == WORK
    assert a.validity_checks == b.validity_checks and 3000 <= a.validity_checks < 3000 + 1000
    assert a.reason.startswith(f"no joint-space path found within planning_work = 3000 state checks "
                               f"({a.validity_checks} used, ")


def test_invalid_end_states_are_reported(robot, checker):
    rest = rest_state(robot).q
    below = rest.copy()
    below[8] = -0.3  # joint_9 pitches the upper part into the ground
    path, info = plan_joint_path(robot, below, rest, checker.is_valid, planning_time=0.1)
    assert path is None and info.status == "invalid_start"
    path, info = plan_joint_path(robot, rest, below, checker.is_valid, planning_time=0.1)
    assert path is None and info.status == "invalid_goal"
    checks = MotionChecks(checker.is_valid, checker.is_valid, checker.is_valid)
    path, info = plan_joint_motion(robot, rest, below, checks, planning_time=0.1)
    assert path is None and info.status == "invalid_goal" and info.validity_checks == 2

    def broken(q):
        raise ValueError("checker failed")

    path, info = plan_joint_motion(robot, rest, rest, MotionChecks(broken, broken, broken), planning_time=0.1)
    assert path is None and info.status == "invalid_start"


def test_bad_arguments_raise(robot, checker):
    rest = rest_state(robot).q
    moved_base = rest.copy()
    moved_base[2] += 0.1
    with pytest.raises(ValueError, match="joint_3 is held"):
        plan_joint_path(robot, rest, moved_base, checker.is_valid)
    for budget in (0.0, -1.0, float("nan"), 1e6):
        with pytest.raises(ValueError, match="planning_time"):
            plan_joint_path(robot, rest, rest, checker.is_valid, planning_time=budget)
    for work in (0, -5, 2.5, True, "100"):
        with pytest.raises(ValueError, match=rf"planning_work must be a whole number of state checks >= 1, "
                                             rf"got {work!r}"):
            plan_joint_path(robot, rest, rest, checker.is_valid, planning_work=work)
        with pytest.raises(ValueError, match="planning_work"):
            plan_joint_motion(robot, rest, rest, MotionChecks(checker.is_valid, checker.is_valid, checker.is_valid),
                              planning_work=work)
    with pytest.raises(ValueError, match="unknown planner"):
        plan_joint_path(robot, rest, rest, checker.is_valid, planner="Dijkstra")
    with pytest.raises(ValueError, match="resolution"):
        plan_joint_path(robot, rest, rest, checker.is_valid, resolution=0.0)


def test_motion_step_bounds_the_link_displacement(robot):
    """No box corner moves more than the resolution between states one step apart (random
    directions and configurations, corners from the link frames)."""
    from snake_head_planner.judge.validity import box_corners
    from snake_head_planner.model.kinematics import link_frames

    moving = np.array(default_moving_joints(robot))
    step = motion_step(robot, moving, 0.002)
    corners = box_corners(robot)
    rng = np.random.default_rng(5)
    worst = 0.0
    for _ in range(300):
        q = rng.uniform(robot.lower_limits, robot.upper_limits)
        d = np.zeros(robot.n_joints)
        d[moving] = rng.normal(size=moving.size)
        d *= step / np.linalg.norm(d)
        pts = [np.einsum("jab,jkb->jka", f[:, :3, :3], corners) + f[:, None, :3, 3] for f in link_frames(robot, np.stack((q, q + d)))]
        worst = max(worst, float(np.linalg.norm(pts[1] - pts[0], axis=-1).max()))
    assert 0.0002 < worst <= 0.002


def test_no_leak_warnings_at_exit(tmp_path):
    script = (
        "from snake_head_planner.model.robot import load_robot\n"
        "from snake_head_planner.motion.joint_space import plan_joint_path\n"
        "from snake_head_planner.motion.trajectory import rest_state\n"
        "r = load_robot(); q = rest_state(r).q; g = q.copy(); g[7] = 0.3\n"
        "def valid(x):\n"
        "    return abs(x[7] - 0.15) > 0.05 or x[9] > 0.2\n"
        "path, info = plan_joint_path(r, q, g, valid, planning_time=2.0)\n"
        "print(info.status)\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"
    assert "leak" not in out.stderr, out.stderr


class _Band:
    """Valid unless joint_10 lies in (low, high) rad; with ``many`` (the batched motion
    validator's path) or without (OMPL's own discrete validator)."""

    def __init__(self, low: float, high: float, batched: bool) -> None:
        self.low, self.high = low, high
        if batched:
            self.many = lambda q: ~((self.low < q[:, 9]) & (q[:, 9] < self.high))

    def __call__(self, q) -> bool:
        return not (self.low < q[9] < self.high)


@pytest.mark.parametrize("batched", [False, True])
@pytest.mark.parametrize("width, found", [(1.05, False), (0.0, True)])
def test_a_band_one_step_wide_cannot_be_stepped_over(robot, width, found, batched):
    """Joint_10 must cross [0.1, 0.1 + width * step] rad to reach the goal; a band wider than
    the motion step spans every dimension, so no valid path exists and none may be returned."""
    rest = rest_state(robot).q
    goal = rest.copy()
    goal[9] = 0.5
    step = motion_step(robot, default_moving_joints(robot), DEFAULT_RESOLUTION)
    valid = _Band(0.1, 0.1 + width * step, batched)

    path, info = plan_joint_path(robot, rest, goal, valid, planning_time=1.0, seed=2)
    assert (path is not None) == found, info
    assert info.step == step


def test_a_lift_is_reused_from_a_state_part_way_along_it(robot, checks):
    """A goal that supersedes a running lift splices onto it: the rest of the kept lift is
    reused from there (it ends in the air, starts exactly at the given state), and a state far
    from any kept lift gets a lift of its own."""
    from snake_head_planner.motion.lift import lift_path

    rest = rest_state(robot).q
    step = motion_step(robot, default_moving_joints(robot), DEFAULT_RESOLUTION)
    calls = [0]
    counted = MotionChecks(*(Guarded(c, calls) for c in (checks.state, checks.air, checks.lift)))
    full = lift_path(robot, rest, counted, step, Budget(80_000, 60.0, calls))
    assert full is not None and len(full) >= 3 and checks.air(full[-1])
    mid = 0.5 * (full[1] + full[2])
    rest_of = lift_path(robot, mid, counted, step, Budget(80_000, 60.0, calls))
    assert rest_of is not None and np.array_equal(rest_of[0], mid)
    assert len(rest_of) == len(full) - 1 and np.allclose(rest_of[1:], full[2:], atol=1e-12)
    _assert_drags_nothing(robot, rest_of, step)


def test_a_batched_segment_check_gives_the_per_state_answer(robot, checks):
    # segment_valid hands a checker with `many` its states in batches (coarse to fine): the same
    # states as one at a time, so the same answer on segments that pass and fail anywhere
    rng = np.random.default_rng(7)
    starts = [plan_head_pose(robot, *goal).q for goal in GOALS.values()]
    step = motion_step(robot, default_moving_joints(robot), DEFAULT_RESOLUTION)
    answers = []
    for k in range(120):
        a = starts[k % 2]
        b = a.copy()
        b[7:] += rng.uniform(-1.0, 1.0, 9) * rng.uniform(0.01, 0.6)
        one_by_one = segment_valid(a, b, step, lambda q: checks.state(q))
        assert segment_valid(a, b, step, checks.state) == one_by_one
        answers.append(one_by_one)
    assert 0.1 < np.mean(answers) < 0.9, np.mean(answers)


def test_a_lift_search_ends_on_its_work_budget_or_when_its_grid_is_exhausted(robot):
    """A lift that cannot end in the air (``air`` refuses everything) on a grid valid within 2
    steps of the start: a small budget stops the search at the same state check every time
    (at most one node's expansion past it: 8 neighbours, 2 checks each, and the air check); a
    large one lets it exhaust the grid, and the budget says nothing ran out."""
    from snake_head_planner.motion.lift import LIFT_STEP, lift_path

    rest = rest_state(robot).q
    pitch = np.array([j for j in default_moving_joints(robot) if robot.joint_types[j] == "pitch"])
    step = motion_step(robot, default_moving_joints(robot), DEFAULT_RESOLUTION)

    def near(q) -> bool:
        return bool(np.all(np.abs(q[pitch] - rest[pitch]) < 2.5 * LIFT_STEP))

    used = []
    for work in (100, 100, 1_000_000):
        calls = [0]
        budget = Budget(work, 120.0, calls)
        counted = MotionChecks(*(Guarded(c, calls) for c in (near, lambda q: False, near)))
        assert lift_path(robot, rest, counted, step, budget) is None
        used.append(calls[0])
        if work == 100:
            assert budget.exhausted() == WORK and 100 <= calls[0] <= 100 + 2 * 8 + 1
            assert budget.why("no lift found").startswith(
                f"no lift found within planning_work = 100 state checks ({calls[0]} used")
        else:
            assert budget.exhausted() == "" and 1000 < calls[0] < work
            assert budget.why("no lift found").startswith(
                f"no lift found: the search ended with nothing left to try ({calls[0]} ")
    assert used[0] == used[1]
