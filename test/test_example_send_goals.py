"""examples/send_goals.py against a running sim_node and planner_node (on sim time): one line per
goal; a reachable goal is planned and tracked, an unreachable one is reported refused and the
script exits 1."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from ros_env import isolated_domain, stop_process

pytestmark = pytest.mark.ros  # every test here starts ROS nodes or rclpy

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "send_goals.py"
REACHABLE = ["-0.1", "0.1", "0.45", "0", "1", "1"]  # from rest by today's head path (README)
UNREACHABLE = ["2.0", "0", "0.3", "1", "0", "0"]  # 2 m away: farther than the 1.38 m robot reaches


def test_send_goals_plans_and_tracks_every_goal(tmp_path):
    with isolated_domain(tmp_path / "ros_log") as (_, env):
        logs = {name: open(tmp_path / f"{name}.log", "w") for name in ("sim", "planner")}
        procs = [
            subprocess.Popen([sys.executable, "-m", "snake_head_sim.node.sim_node", "--ros-args",
                              "-p", "real_time_factor:=2.0"], env=env, stdout=logs["sim"], stderr=subprocess.STDOUT),
            subprocess.Popen([sys.executable, "-m", "snake_head_planner.node.planner_node", "--ros-args",
                              "-p", "use_sim_time:=true"], env=env, stdout=logs["planner"], stderr=subprocess.STDOUT),
        ]
        try:
            res = subprocess.run([sys.executable, str(EXAMPLE), "--timeout", "120",
                                  "--goal", *REACHABLE, "--goal", *UNREACHABLE], env=env, capture_output=True,
                                 text=True, timeout=400)
        finally:
            for p in procs:
                stop_process(p)
            for f in logs.values():
                f.close()
    planner_log = (tmp_path / "planner.log").read_text()
    lines = res.stdout.strip().splitlines()
    assert res.returncode == 1 and len(lines) == 2, res.stdout + res.stderr + planner_log[-2000:]
    assert lines[0].startswith("goal (-0.1, 0.1, 0.45)")
    ground = re.search(r"ERROR refused \(ground\): the upper part goes ([\d.e+-]+) m below the ground", lines[0])
    if ground:
        # a ground graze below the sim's contact noise (21 um measured) would refuse this goal at
        # times; the graze is 110 um, so this branch is not taken: kept so a regression names itself.
        assert float(ground.group(1)) < 1e-4
    else:
        assert ": OK " in lines[0] and "NOT" not in lines[0], lines[0]
        error = float(re.search(r"largest joint error ([\d.]+) deg", lines[0]).group(1))
        assert 0.0 <= error < 1.0
        assert float(re.search(r"tracked in ([\d.]+) s", lines[0]).group(1)) > 1.0
    assert lines[1].startswith("goal (2.0, 0.0, 0.3)") and ": ERROR " in lines[1] and "unreachable" in lines[1]
    assert "tracked" not in lines[1]
