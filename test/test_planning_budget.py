"""The joint-space planner's budget is work (state checks), not wall time.

The same seeded goal gives the same trajectory bytes, and a search that finds nothing stops at
the same state check, on an idle machine and with both cores taken by busy loops; a budget
below one state check is a refused parameter in the core, the node's table and the command.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from snake_head_planner.judge.fast_validity import FastValidity
from snake_head_planner.judge.joint_checks import WORK
from snake_head_planner.motion import trajectory as tj
from snake_head_planner.motion.joint_space import plan_joint_path
from snake_head_planner.motion.plan import plan_head_pose
from snake_head_planner.motion.planner_params import PARAMETERS, load_defaults

# From rest to this goal, a sphere where the unobstructed motion passes makes the lift off the
# ground and the motion in the air search: ~8,400 state checks, most of them the lift's
GOAL = (["-0.35", "0.15", "0.55"], ["0", "1", "1"])
SPHERE = "- {id: 1, centre: [-0.4584, -0.2456, 0.3444], radius: 0.06}\n"
SHORT_WORK = 6000  # state checks: the lift off the ground runs out of them
# Straight from rest in nine joints: the straight segment lifts the flat upper part (unstable)
# and RRTConnect searches without crossing the slab of stable flat states
NO_PATH_GOAL = ([-0.6049, 0.0409, 0.291], [-0.6443, -0.3762, -0.6659])
HOGS = 2  # busy loops: both cores of the machine this runs on


def _trajectory_command(*args: str) -> dict:
    res = subprocess.run([sys.executable, "-m", "snake_head_sim.cli.main", "trajectory", *args, "--json", "--points"],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode in (0, 1), res.stderr
    return json.loads(res.stdout)


def _digest(out: dict) -> str:
    """sha1 of the trajectory's positions (K, 16) and times (K,) as float64 bytes."""
    q = np.array([p["q"] for p in out["points"]], dtype=np.float64)
    t = np.array([p["t"] for p in out["points"]], dtype=np.float64)
    return hashlib.sha1(q.tobytes() + t.tobytes()).hexdigest()


def _plans(spheres, robot, checker) -> dict:
    """What the tests compare: the pipeline (fresh processes, config/planner.yaml's budget) and
    a search by OMPL alone that finds nothing (in this process)."""
    found = _trajectory_command("--position", *GOAL[0], "--tangent", *GOAL[1], "--obstacles", str(spheres))
    short = _trajectory_command("--position", *GOAL[0], "--tangent", *GOAL[1], "--obstacles", str(spheres),
                                "--planning-work", str(SHORT_WORK))
    goal = plan_head_pose(robot, *NO_PATH_GOAL).q
    _, searched = plan_joint_path(robot, tj.rest_state(robot).q, goal, checker.is_valid, planning_time=300.0,
                                  seed=4, planning_work=3000)
    return {
        "found": (found["status"], found["motion"], found["joint_space"]["validity_checks"], _digest(found)),
        "short": (short["status"], short["reason_code"], short["joint_space"]["exhausted"],
                  short["joint_space"]["validity_checks"]),
        "searched": (searched.status, searched.exhausted, searched.validity_checks),
    }


def test_the_same_goal_plans_the_same_on_an_idle_and_a_busy_machine(tmp_path, robot):
    spheres = tmp_path / "spheres.yaml"
    spheres.write_text(SPHERE)
    checker = FastValidity(robot, com_margin=0.005)
    idle = _plans(spheres, robot, checker)
    assert idle["found"][:2] == ("ok", "joint_space") and idle["found"][2] > 4000
    assert idle["short"][:3] == ("error", "no_path", WORK) and idle["short"][3] >= SHORT_WORK
    assert idle["searched"][:2] == ("no_path", WORK)
    hogs = []
    try:
        for _ in range(HOGS):
            hogs.append(subprocess.Popen([sys.executable, "-c", "while True: pass"]))
        busy = _plans(spheres, robot, checker)
        assert all(h.poll() is None for h in hogs)  # the cores were busy all along
    finally:
        for h in hogs:
            os.kill(h.pid, signal.SIGKILL)
            h.wait()
    assert busy == idle


def test_a_work_budget_below_one_state_check_is_refused(tmp_path):
    for work in (0, -1, 0.5, 1000.0, True, None):
        with pytest.raises(ValueError, match=rf"^planning_work must be a whole number of state checks >= 1, "
                                             rf"got {work!r}$"):
            tj.TrajectoryConfig(planning_work=work)
    assert tj.TrajectoryConfig(planning_work=1).planning_work == 1
    from snake_head_msgs_py.parameters import parameter_descriptor

    spec = next(s for s in PARAMETERS if s.name == "planning_work")
    defaults = load_defaults()
    described = parameter_descriptor(spec)  # what the node declares; rclpy enforces it
    assert [(r.from_value, r.step) for r in described.integer_range] == [(1, 1)] and not described.floating_point_range
    assert 1 <= defaults["planning_work"] <= described.integer_range[0].to_value
    assert tj.config_from_parameters(defaults).planning_work == defaults["planning_work"]
    for bad, code, words in (("0", 1, "--planning-work must be a whole number of state checks >= 1, got 0"),
                             ("-3", 1, "--planning-work must be a whole number of state checks >= 1, got -3"),
                             ("1e4", 2, "argument --planning-work: invalid int value: '1e4'")):
        res = subprocess.run([sys.executable, "-m", "snake_head_sim.cli.main", "trajectory", "--position", *GOAL[0],
                              "--tangent", *GOAL[1], "--planning-work", bad],
                             capture_output=True, text=True, timeout=120)
        assert res.returncode == code and res.stdout == ""
        lines = [line for line in res.stderr.splitlines() if not line.startswith("pybullet build time")]
        assert len(lines) == 1 and words in lines[0], res.stderr


def test_a_goal_short_of_work_is_refused_naming_the_budget_the_same_way_twice(robot):
    """From rest (the lift off the ground alone costs ~2,000-4,700 state checks), 500 checks
    are not enough: no_path, the budget named with its numbers, the same check count twice."""
    config = tj.TrajectoryConfig(planning_work=500)
    results = [tj.plan_trajectory(robot, tj.rest_state(robot), *NO_PATH_GOAL, config) for _ in range(2)]
    for result in results:
        assert not result.ok and result.reason_code == "no_path"
        assert result.joint_path.exhausted == WORK
        used = result.joint_path.validity_checks
        assert used >= 500
        # a kept lift of the rest pose (an earlier test's) is rechecked, else searched for
        assert result.reason.startswith((
            f"no lift of the links resting on the ground at the start found within planning_work = 500 state checks "
            f"({used} used, ",
            f"no joint-space path found within planning_work = 500 state checks ({used} used, "))
    assert results[0].joint_path.validity_checks == results[1].joint_path.validity_checks
