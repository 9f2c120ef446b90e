"""Shared fixtures: the robot of config/robot.yaml and a few solved backbones."""

from __future__ import annotations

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
