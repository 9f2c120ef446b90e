"""Shared fixtures: the robot of config/robot.yaml and a few solved backbones."""

from __future__ import annotations

import os

import numpy as np
import pytest

from snake_head_planner.backbone import base_arc, build_backbone
from snake_head_planner.robot import load_robot

# A goal with a moderate shape change, reachable, head raised 0.35 m.
GOAL_POSITION = np.array([-0.30, -0.20, 0.35])
GOAL_TANGENT = np.array([-1.0, 0.0, 0.0])


@pytest.fixture(scope="session")
def robot():
    return load_robot()


@pytest.fixture(scope="session")
def arc(robot):
    return base_arc(robot)


@pytest.fixture(scope="session")
def backbone(robot):
    return build_backbone(robot, GOAL_POSITION, GOAL_TANGENT)


@pytest.fixture(scope="session", autouse=True)
def _ros_log_dir(tmp_path_factory):
    """rclpy in the test process itself logs to a temporary folder, not ~/.ros/log."""
    os.environ.setdefault("ROS_LOG_DIR", str(tmp_path_factory.mktemp("ros_log")))
