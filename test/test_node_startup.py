"""Both nodes refuse a bad robot file or an out-of-range parameter at start-up with one FATAL
line and exit status 1 — no traceback (they are started by scripts and launch files)."""

from __future__ import annotations

import shutil
import subprocess
import sys

import pytest

from ros_env import isolated_domain
from snake_head_planner.config import config_dir

_CASES = [
    ("snake_head_planner.planner_node", ["-p", "robot_file:={bad}"], "robot file"),
    ("snake_head_planner.planner_node", ["-p", "window:=20"], "window"),
    ("snake_head_sim.sim_node", ["-p", "robot_file:={missing}"], "cannot read robot file"),
    ("snake_head_sim.sim_node", ["-p", "time_step:=5.0"], "time_step"),
    ("snake_head_sim.sim_node", ["-p", "initial_joint_positions:=[1.0]"], "16 finite angles"),
    ("snake_head_planner.planner_node", [], "planner parameter file"),  # with a malformed planner.yaml
]
_MALFORMED_PLANNER_YAML = "planner_node: {ros__parameters: {window: 3}\n"


@pytest.mark.parametrize("module, params, words", _CASES)
def test_bad_start_up_input_is_one_line_and_exit_1(tmp_path, module, params, words):
    bad = tmp_path / "robot.yaml"
    bad.write_text("robot: [this is not, a robot\n")
    params = [p.format(bad=bad, missing=tmp_path / "none.yaml") for p in params]
    with isolated_domain(tmp_path / "ros_log") as (_, env):
        if not params:
            config = tmp_path / "config"
            shutil.copytree(config_dir(), config)
            (config / "planner.yaml").write_text(_MALFORMED_PLANNER_YAML)
            env = dict(env, SNAKE_HEAD_CONFIG_DIR=str(config))
        res = subprocess.run([sys.executable, "-m", module, "--ros-args", *params], env=env,
                             capture_output=True, text=True, timeout=60)
    assert res.returncode == 1, res.stderr
    assert "Traceback" not in res.stderr
    lines = [line for line in res.stderr.splitlines() if line.strip() and not line.startswith("pybullet build time")]
    assert len(lines) == 1 and "[FATAL]" in lines[0] and "cannot start" in lines[0] and words in lines[0], res.stderr
