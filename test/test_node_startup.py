"""Both nodes refuse a bad robot file or an out-of-range parameter at start-up with one FATAL
line and exit status 1 — no traceback (they are started by scripts and launch files)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from ros_env import isolated_domain

_CASES = [
    ("snake_head_planner.planner_node", ["-p", "robot_file:={bad}"], "robot file"),
    ("snake_head_planner.planner_node", ["-p", "window:=20"], "window"),
    ("snake_head_sim.sim_node", ["-p", "robot_file:={missing}"], "cannot read robot file"),
    ("snake_head_sim.sim_node", ["-p", "time_step:=5.0"], "time_step"),
]


@pytest.mark.parametrize("module, params, words", _CASES)
def test_bad_start_up_input_is_one_line_and_exit_1(tmp_path, module, params, words):
    bad = tmp_path / "robot.yaml"
    bad.write_text("robot: [this is not, a robot\n")
    params = [p.format(bad=bad, missing=tmp_path / "none.yaml") for p in params]
    with isolated_domain(tmp_path / "ros_log") as (_, env):
        res = subprocess.run([sys.executable, "-m", module, "--ros-args", *params], env=env,
                             capture_output=True, text=True, timeout=60)
    assert res.returncode == 1, res.stderr
    assert "Traceback" not in res.stderr
    fatal = [line for line in res.stderr.splitlines() if "[FATAL]" in line]
    assert len(fatal) == 1 and "cannot start" in fatal[0] and words in fatal[0], res.stderr
