"""Shared fixtures (the robot of config/robot.yaml and a few solved backbones) and the ``ros``
marker's rules.

A test marked ``ros`` (it starts rclpy or a ROS node process: DDS, a domain) runs with
``ROS_DOMAIN_ID`` set to a domain of the shared pool held for it alone, so that nothing it starts
meets another test, another xdist worker or another run. Every other test runs with
``ROS_DOMAIN_ID`` set to :data:`ros_env.UNMARKED_DOMAIN`, which is no number: rclpy initialised
in the test process, :func:`ros_env.isolated_domain` and any child process that calls
``rclpy.init`` fail there, so a test that needs ROS and is not marked is caught rather than run
on a shared domain (importing rclpy and building messages stay allowed).
"""

from __future__ import annotations

import os
import signal
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest
from hypothesis import settings

from ros_env import UNMARKED_DOMAIN, UnmarkedRosTest
from snake_head_planner.curves.backbone import base_arc, build_backbone
from snake_head_planner.model.robot import load_robot
from snake_head_sim.tools.demo_children import free_domain

# A run started with SIGINT ignored (a background job, nohup) passes that on to every child the
# tests start, and a child then cannot be stopped with Ctrl-C: start them as a terminal would
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

# Hypothesis checks properties, not wall time: its 200 ms default deadline failed examples of the
# message round trips on a loaded machine running the suite on both cores
settings.register_profile("suite", deadline=None)
settings.load_profile("suite")

# A goal with a moderate shape change, reachable, head raised 0.35 m.
GOAL_POSITION = np.array([-0.30, -0.20, 0.35])
GOAL_TANGENT = np.array([-1.0, 0.0, 0.0])


@pytest.fixture(scope="session")
def robot():
    return load_robot()


@pytest.fixture(scope="session")
def sim_params():
    """The sim core's settings of the sim node's declared defaults (config/sim.yaml)."""
    from snake_head_sim.node.sim_params import load_defaults, node_config

    return node_config(load_defaults()).sim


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


# Test files by their time, the longest first. `./dev test` sends each file whole to one of two
# workers in collection order (--dist loadfile): a long file started last would keep one worker busy
# alone at the end. Measured with --durations=0 on two workers; a file not named here keeps its
# place after them, so a stale list only costs time.
_LONGEST_FIRST = (
    "test_head_search.py", "test_faults.py", "test_report.py", "test_planner_node.py", "test_goal_sequence.py",
    "test_cli_plan.py", "test_fast_validity.py", "test_replay.py", "test_recorder.py", "test_workspace.py",
    "test_bag_hostile.py", "test_sim_node.py", "test_scenario.py", "test_sim_physics.py", "test_planning_budget.py",
    "test_joint_space.py", "test_judge.py", "test_demo.py", "test_colcon_layout.py", "test_reach_sim.py",
)


def pytest_collection_modifyitems(config, items):
    """The files of :data:`_LONGEST_FIRST` first, in its order; the order within a file kept."""
    rank = {name: k for k, name in enumerate(_LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))


@contextmanager
def _domain_env(value: str) -> Iterator[None]:
    old = os.environ.get("ROS_DOMAIN_ID")
    os.environ["ROS_DOMAIN_ID"] = value
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("ROS_DOMAIN_ID", None)
        else:
            os.environ["ROS_DOMAIN_ID"] = old


@pytest.hookimpl(wrapper=True)
def pytest_runtest_protocol(item, nextitem):
    """Setup, call and teardown of a ``ros`` test on a domain of its own; of any other test on
    :data:`ros_env.UNMARKED_DOMAIN` (module fixtures start in their first test's setup)."""
    if item.get_closest_marker("ros"):
        with free_domain() as domain, _domain_env(str(domain)):
            return (yield)
    with _domain_env(UNMARKED_DOMAIN):
        return (yield)


def _guard_rclpy_init() -> None:
    """Make ``rclpy.Context.init`` (behind every ``rclpy.init``) refuse in unmarked tests with a
    sentence naming the marker, explicit ``domain_id`` or not."""
    from rclpy.context import Context  # ROS is installed wherever the suite runs: never skipped

    init = Context.init

    def guarded_init(self, *args, **kwargs):
        if os.environ.get("ROS_DOMAIN_ID") == UNMARKED_DOMAIN:
            raise UnmarkedRosTest("rclpy.init")
        return init(self, *args, **kwargs)

    Context.init = guarded_init


_guard_rclpy_init()
