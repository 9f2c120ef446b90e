"""The planning core imports without rclpy, message packages or pybullet."""

from __future__ import annotations

import pkgutil
import subprocess
import sys

import snake_head_planner

NODE_MODULES = {"planner_node", "goal_command", "node_main"}  # ROS adapters, allowed to import rclpy


def test_core_modules_import_with_ros_and_pybullet_blocked():
    core = sorted(m.name for m in pkgutil.iter_modules(snake_head_planner.__path__) if m.name not in NODE_MODULES)
    assert {"backbone", "bezier", "discretization", "kinematics", "robot", "plan"} <= set(core)
    blocked = ["rclpy", "pybullet", "geometry_msgs", "sensor_msgs", "trajectory_msgs", "std_msgs"]
    code = "import sys\n" + "".join(f"sys.modules[{b!r}] = None\n" for b in blocked)
    code += "".join(f"import snake_head_planner.{m}\n" for m in core)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
