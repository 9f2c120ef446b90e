"""The nodes refuse a bad robot or obstacle file or an out-of-range or mistyped parameter (given with -p or
in a parameter file) at start-up with one FATAL line and exit status 1 — no traceback (they are
started by scripts and launch files)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from ros_env import isolated_domain

pytestmark = pytest.mark.ros  # every test here starts ROS nodes or rclpy

_CASES = [
    ("snake_head_planner.node.planner_node", ["-p", "robot_file:={bad}"], "robot file"),
    ("snake_head_planner.node.planner_node", ["-p", "window:=20"], "window"),
    ("snake_head_sim.node.sim_node", ["-p", "robot_file:={missing}"], "cannot read robot file"),
    ("snake_head_sim.node.sim_node", ["-p", "time_step:=5.0"], "time_step"),
    ("snake_head_sim.node.sim_node", ["-p", "initial_joint_positions:=[1.0]"], "16 finite angles"),
    ("snake_head_planner.node.planner_node", ["--params-file", "{params}"], "zmp_margin 2.0 is outside"),
    ("snake_head_planner.node.planner_node", ["-p", "zmp_margin:=-0.5"], "zmp_margin out of range"),
    ("snake_head_planner.node.planner_node", ["-p", "obstacle_clearance:=-1.0"], "obstacle_clearance out of range"),
    ("snake_head_sim.node.sim_node", ["-p", "max_obstacles:=100000"], "max_obstacles out of range"),
    # parameter files rcl would answer with a traceback (missing, not YAML) or ignore (the rest)
    ("snake_head_planner.node.planner_node", ["--params-file", "{missing}"], "none.yaml: no such file"),
    ("snake_head_planner.node.planner_node", ["--params-file", "{bad}"], "robot.yaml: not valid YAML"),
    ("snake_head_planner.node.planner_node", ["--params-file", "{empty}"], "empty.yaml is empty"),
    ("snake_head_planner.node.planner_node", ["--params-file", "{sim}"], "has no section for node /planner_node"),
    ("snake_head_sim.node.obstacle_node", ["--params-file", "{unknown}"], "/obstacle_node has no parameter rat"),
    ("snake_head_sim.node.recorder_node", ["--params-file", "{sim}"], "has no section for node /recorder_node"),
    ("snake_head_planner.node.planner_node", ["-p", "window:=3.5"], "expecting type 'INTEGER'"),
    ("snake_head_sim.node.obstacle_node", ["-p", "obstacles_file:={missing}"], "cannot read obstacle file"),
    ("snake_head_sim.node.obstacle_node", ["-p", "obstacles_file:={bad}"], "robot.yaml"),
]
_OUT_OF_RANGE_PLANNER_YAML = "planner_node:\n  ros__parameters:\n    zmp_margin: 2.0\n"


@pytest.mark.parametrize("module, params, words", _CASES)
def test_bad_start_up_input_is_one_line_and_exit_1(tmp_path, module, params, words):
    bad = tmp_path / "robot.yaml"
    bad.write_text("robot: [this is not, a robot\n")
    (tmp_path / "planner.yaml").write_text(_OUT_OF_RANGE_PLANNER_YAML)
    (tmp_path / "empty.yaml").write_text("")
    (tmp_path / "sim.yaml").write_text("sim_node:\n  ros__parameters:\n    gui: false\n")
    (tmp_path / "unknown.yaml").write_text("obstacle_node:\n  ros__parameters:\n    rat: 5.0\n")
    params = [p.format(bad=bad, missing=tmp_path / "none.yaml", params=tmp_path / "planner.yaml",
                       empty=tmp_path / "empty.yaml", sim=tmp_path / "sim.yaml", unknown=tmp_path / "unknown.yaml")
              for p in params]
    with isolated_domain(tmp_path / "ros_log") as (_, env):
        res = subprocess.run([sys.executable, "-m", module, "--ros-args", *params], env=env,
                             capture_output=True, text=True, timeout=60)
    assert res.returncode == 1, res.stderr
    assert "Traceback" not in res.stderr
    lines = [line for line in res.stderr.splitlines() if line.strip() and not line.startswith("pybullet build time")]
    assert len(lines) == 1 and "[FATAL]" in lines[0] and "cannot start" in lines[0] and words in lines[0], res.stderr
