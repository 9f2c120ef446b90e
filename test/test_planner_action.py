"""The planner executing through the FollowJointTrajectory action over DDS (``execution:=action``):
a cancel through its ``~/cancel`` stops the motion and is reported canceled, a planned goal reaches
its goal and is reported succeeded, a goal while one runs supersedes it truthfully; and a planner
with no action server answers ``no_executor`` within its ``action_timeout``. One sim, two planner
processes (the second in a namespace of its own, where no server is) for all the checks; the sim
starts with the head raised at README_GOAL, so that every motion is a short head path."""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.ros

README_GOAL = ((-0.1, 0.1, 0.45), (0.0, 1.0, 1.0))
GOAL_B = ((-0.35, 0.15, 0.55), (0.0, 1.0, 1.0))
LONELY = "/lonely"  # the second planner's namespace: its action name resolves where no server is
HEAD_TOL_M = 0.01  # the head tip this close to its goal (the planner re-aims misses over 3 mm)
MOTION_S = 300.0  # s wall for a plan and a ~3 s (sim time) motion on a busy machine
STILL_RAD = 5e-3  # rad, largest joint change over 1 s of sim time of a robot that stands


@pytest.fixture(scope="module")
def rig(tmp_path_factory, robot):
    import subprocess
    import sys

    from diagnostic_msgs.msg import DiagnosticStatus
    from geometry_msgs.msg import PoseStamped
    from std_srvs.srv import Trigger

    from ros_env import isolated_domain, stop_process
    from ros_system import START_S, Graph, System
    from snake_head_msgs_py import qos, topics
    from snake_head_msgs_py.geometry import base_pose_from_msg
    from snake_head_msgs_py.plan_status import plan_status_from_msg

    tmp = tmp_path_factory.mktemp("planner_action")
    with isolated_domain(tmp / "ros_log") as (domain, env):
        graph = Graph(domain)
        system = System(env, tmp, graph)
        lonely = None
        try:
            n = graph.node
            graph.base = []
            n.create_subscription(PoseStamped, topics.BASE_POSE, lambda m: graph.base.append(base_pose_from_msg(m)),
                                  qos.BASE_POSE_QOS)
            graph.lonely_statuses = []
            lonely_status = n.create_subscription(DiagnosticStatus, LONELY + topics.PLAN_STATUS,
                                                  lambda m: graph.lonely_statuses.append(plan_status_from_msg(m)),
                                                  qos.PLAN_STATUS_QOS)
            graph.lonely_goal = n.create_publisher(PoseStamped, LONELY + topics.GOAL, qos.GOAL_QOS)
            graph.cancel = n.create_client(Trigger, "/planner_node/cancel")
            graph.lonely_cancel = n.create_client(Trigger, LONELY + "/planner_node/cancel")
            # half real time: the test's cancel lands mid-motion even when this process is slow to react
            system.start_sim("-p", f"initial_joint_positions:={_raised(robot)}", "-p", "real_time_factor:=0.5")
            # in /lonely, on the robot's state topics; its follow_joint_trajectory has no server
            log = open(tmp / "planner_lonely.log", "w")
            lonely = subprocess.Popen(
                [sys.executable, "-m", "snake_head_planner.node.planner_node", "--ros-args", "-r", f"__ns:={LONELY}",
                 "-r", f"joint_states:={topics.JOINT_STATES}", "-r", f"snake_head/base_pose:={topics.BASE_POSE}",
                 "-p", "use_sim_time:=true", "-p", "execution:=action", "-p", "action_timeout:=1.0"],
                env=env, stdout=log, stderr=subprocess.STDOUT)
            system.start_planner("-p", "execution:=action")
            assert graph.spin_until(lambda: graph.lonely_goal.get_subscription_count() > 0
                                    and lonely_status.get_publisher_count() > 0, START_S), "lonely planner not up"
            for client in (graph.cancel, graph.lonely_cancel):
                assert graph.spin_until(client.service_is_ready, START_S), "no ~/cancel service"
            yield graph, system
        finally:
            if lonely is not None:
                stop_process(lonely)
                log.close()
            system.close()
            graph.close()


def _raised(robot) -> str:
    """The joint positions (a parameter value) at the end of the planned motion from rest to
    README_GOAL: a raised head, from which the goals here are head paths of ~2.5 s."""
    from snake_head_planner.motion import planner_params, trajectory as tj
    from snake_head_planner.motion.replan import rest_state

    config = tj.config_from_parameters(planner_params.load_defaults())
    result = tj.plan_trajectory(robot, rest_state(robot), np.array(README_GOAL[0]), np.array(README_GOAL[1]) / 2**0.5,
                                config, [], config.acceptance(robot, None), None)
    assert result.ok, result.reason
    q = result.trajectory.state_at(result.trajectory.duration).q
    return "[" + ",".join(repr(float(v)) for v in q) + "]"


def _call_cancel(graph, client):
    from std_srvs.srv import Trigger

    future = client.call_async(Trigger.Request())
    assert graph.spin_until(future.done, 30.0), "~/cancel did not answer"
    return future.result()


def _outcomes(graph, goal_id: str) -> list[str]:
    return [s.values.get("outcome") for s in graph.statuses if s.goal_id == goal_id]


def _wait_outcome(graph, goal_id: str, wanted: set[str], timeout: float = MOTION_S):
    """The goal's first status whose outcome is in ``wanted``."""
    found = lambda: [s for s in graph.statuses if s.goal_id == goal_id and s.values.get("outcome") in wanted]  # noqa: E731
    assert graph.spin_until(lambda: bool(found()), timeout), (goal_id, _outcomes(graph, goal_id))
    return found()[0]


def _head(graph, robot) -> np.ndarray:
    from snake_head_planner.model.kinematics import chain_points

    return chain_points(robot, graph.measured(), graph.base[-1] if graph.base else None)[-1]


def test_without_an_action_server_the_goal_is_refused_no_executor(rig):
    """One ERROR line naming the missing server and the timeout, after at most about that wait;
    the planner goes on answering (a second goal, ~/cancel)."""
    from snake_head_msgs_py.goal import goal_to_msg

    graph, _ = rig
    for k in range(2):
        stamp = 1_000_000_000 + k
        graph.lonely_goal.publish(goal_to_msg(*README_GOAL, stamp))
        mine = lambda: [s for s in graph.lonely_statuses if s.goal_id == str(stamp)  # noqa: E731
                        and s.values.get("reason_code") != "no_state"]
        assert graph.spin_until(lambda: bool(mine()), 120.0), [s.message for s in graph.lonely_statuses]
        status = mine()[0]
        assert status.level == "ERROR" and status.values["reason_code"] == "no_executor", status.message
        assert "no FollowJointTrajectory action server at /lonely/follow_joint_trajectory" in status.message
        assert "action_timeout = 1 s" in status.message and "\n" not in status.message
    answer = _call_cancel(graph, graph.lonely_cancel)
    assert not answer.success and "no goal" in answer.message


def test_a_cancel_through_the_planner_stops_the_motion(rig, robot):
    graph, _ = rig
    goal_id = graph.plan(*GOAL_B).goal_id
    running = _wait_outcome(graph, goal_id, {"accepted", "refused", "executed", "aborted"})
    assert running.values["outcome"] == "accepted" and running.values["action_result"] == "running", running.message
    graph.spin_until_sim(graph.sim_ns() + 800_000_000)  # under way (it starts replan_lead = 0.3 s after it was sent)
    answer = _call_cancel(graph, graph.cancel)
    assert answer.success, answer.message
    canceled = _wait_outcome(graph, goal_id, {"canceled", "executed", "aborted"})
    assert canceled.values["outcome"] == "canceled" and canceled.level == "WARN", canceled.message
    graph.spin_until_sim(graph.sim_ns() + 500_000_000)
    held = graph.measured()
    graph.spin_until_sim(graph.sim_ns() + 1_000_000_000)
    assert np.abs(graph.measured() - held).max() < STILL_RAD  # it stands, short of its goal
    assert np.linalg.norm(_head(graph, robot) - GOAL_B[0]) > 3 * HEAD_TOL_M
    assert "executed" not in _outcomes(graph, goal_id)
    again = _call_cancel(graph, graph.cancel)
    assert not again.success and "no goal" in again.message


def test_a_goal_executed_through_the_action_reaches_it(rig, robot):
    graph, _ = rig
    goal_id = graph.plan(*GOAL_B).goal_id
    done = _wait_outcome(graph, goal_id, {"executed", "aborted", "refused", "canceled"})
    assert done.level == "OK" and done.values["action_result"] == "succeeded", done.message
    assert done.values["error_code"] == 0.0 and done.values["error_name"] == "SUCCESSFUL"
    graph.spin_for(1.0)  # settled
    assert np.linalg.norm(_head(graph, robot) - GOAL_B[0]) < HEAD_TOL_M


def test_a_newer_goal_supersedes_the_running_one_truthfully(rig, robot):
    """Goal b, and goal c while b runs: b is aborted (replaced) or, had it ended first, executed —
    never both; c reaches its goal."""
    graph, _ = rig
    b = graph.plan(*README_GOAL).goal_id
    _wait_outcome(graph, b, {"accepted", "executed"})
    c = graph.plan(*GOAL_B).goal_id
    done = _wait_outcome(graph, c, {"executed", "aborted", "refused", "canceled"})
    assert done.values["action_result"] == "succeeded", done.message
    graph.spin_for(1.0)
    outcomes = _outcomes(graph, b)
    assert ("executed" in outcomes) != ("aborted" in outcomes), outcomes
    if "aborted" in outcomes:
        aborted = next(s for s in graph.statuses if s.goal_id == b and s.values.get("outcome") == "aborted")
        assert "replaced" in aborted.values["error_string"], aborted.message
    assert np.linalg.norm(_head(graph, robot) - GOAL_B[0]) < HEAD_TOL_M
