"""A moving sphere from the obstacle node that crosses the running motion makes the planner node
replan around it or stop (both nodes real processes on an isolated ROS domain)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters

from ros_env import isolated_domain, stop_process
from snake_head_planner.motion.plan import plan_head_pose
from test_planner_node import GOAL_B, START_GOAL, Harness, _check_trajectory, _head_tip

pytestmark = pytest.mark.ros  # every test here starts ROS nodes or rclpy

CROSS_S = 0.6  # s after the reload at which the sphere's centre is on the head's path
V_LIMIT, A_LIMIT = 0.3, 1.0  # rad/s, rad/s^2: slower than config/planner.yaml
RADIUS = 0.03  # m


@pytest.fixture(scope="module")
def start_q(robot):
    plan = plan_head_pose(robot, *START_GOAL)
    assert plan.ok
    return plan.q


def _set_file(harness: Harness, client, path) -> bool:
    value = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=str(path))
    future = client.call_async(SetParameters.Request(parameters=[ParameterMsg(name="obstacles_file", value=value)]))
    assert harness.spin_until(future.done, 10.0)
    return future.result().results[0].successful


def test_a_sphere_crossing_the_running_motion_replans_or_stops_it(robot, start_q, tmp_path):
    far = tmp_path / "far.yaml"
    far.write_text("- {id: 7, centre: [1.5, 1.5, 0.5], radius: 0.03}\n")
    with isolated_domain(tmp_path / "ros_log") as (domain, env), \
            open(tmp_path / "planner.log", "w") as planner_log, open(tmp_path / "obstacle.log", "w") as ob_log:
        # slow joints (a motion of several seconds): the sphere must meet the motion while it runs,
        # on a machine whose load stretches every step of the test
        planner = subprocess.Popen([sys.executable, "-m", "snake_head_planner.node.planner_node", "--ros-args",
                                    "-p", f"joint_velocity_limit:={V_LIMIT}", "-p",
                                    f"joint_acceleration_limit:={A_LIMIT}"],
                                   env=env, stdout=planner_log, stderr=subprocess.STDOUT)
        obstacles = subprocess.Popen([sys.executable, "-m", "snake_head_sim.node.obstacle_node", "--ros-args",
                                      "-p", f"obstacles_file:={far}", "-p", "rate:=20.0"], env=env,
                                     stdout=ob_log, stderr=subprocess.STDOUT)
        harness = None
        try:
            harness = Harness(domain, robot, env)
            harness.wait_matched()
            params = harness.node.create_client(SetParameters, "/obstacle_node/set_parameters")
            assert harness.spin_until(params.service_is_ready, 15.0), "no obstacle node"
            harness.send_joint_state(start_q)
            goal_id = harness.send_goal(*GOAL_B)
            assert harness.status_for(goal_id).level == "OK"
            assert harness.spin_until(lambda: len(harness.trajectories) == 1)
            old = _check_trajectory(robot, harness.trajectories[0])
            # the sphere starts 0.3 m to the side of the head's path at 80 % of the motion and
            # swings through it and back, CROSS_S after the reload and every 2 CROSS_S after that
            target = _head_tip(robot, old.positions[int(0.8 * (old.times_s.size - 1))])
            start = target + np.array([0.3, 0.0, 0.0])
            moving = tmp_path / "moving.yaml"
            moving.write_text(f"- {{id: 7, centre: {start.tolist()}, radius: {RADIUS}, "
                              f"waypoints: [{target.tolist()}], period: {2 * CROSS_S}}}\n")
            before = len(harness.statuses)
            assert old.times_s[-1] > 3.0 * CROSS_S  # the motion outlasts the first crossing well
            assert _set_file(harness, params, moving)
            assert harness.spin_until(lambda: len(harness.trajectories) == 2, 15.0), "no replan and no stop"
            replanned = lambda: [s for s in harness.statuses[before:] if s.goal_id == goal_id  # noqa: E731
                                 and s.values["outcome"] in ("planned", "stopped", "refused")]
            assert harness.spin_until(lambda: bool(replanned()))
            status = replanned()[-1]
            assert status.values["outcome"] in ("planned", "stopped"), status.message
            new = _check_trajectory(robot, harness.trajectories[1])
            assert new.times_s[-1] > 0.0
        finally:
            if harness is not None:
                harness.close()
            stop_process(obstacles)
            stop_process(planner)
