"""The sim's FollowJointTrajectory action over DDS: a goal tracked to its end within its goal
tolerance, feedback, the JTC's error codes for bad goals, a path tolerance fault, a cancel."""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    from control_msgs.action import FollowJointTrajectory
    from rclpy.action import ActionClient

    from ros_env import isolated_domain
    from ros_system import START_S, Graph, System

    tmp = tmp_path_factory.mktemp("action")
    with isolated_domain(tmp / "ros_log") as (domain, env):
        graph = Graph(domain)
        system = System(env, tmp, graph)
        try:
            system.start_sim()
            client = ActionClient(graph.node, FollowJointTrajectory, "/follow_joint_trajectory")
            assert graph.spin_until(client.server_is_ready, START_S), "no action server"
            yield graph, client
        finally:
            system.close()
            graph.close()


def _goal(robot, q_from, lift, duration=2.0, stamp_ns=0, names=None, times=None, **tolerances):
    from builtin_interfaces.msg import Duration
    from control_msgs.action import FollowJointTrajectory
    from control_msgs.msg import JointTolerance

    from snake_head_msgs_py.joint_trajectory import joint_trajectory_to_msg

    q_to = q_from + lift
    t = np.array([0.0, duration]) if times is None else np.asarray(times)
    zero = np.zeros((t.size, 16))
    goal = FollowJointTrajectory.Goal()
    goal.trajectory = joint_trajectory_to_msg(robot.joint_names, t, np.vstack([q_from] + [q_to] * (t.size - 1)),
                                              zero, zero, stamp_ns)
    if names is not None:
        goal.trajectory.joint_names = names
    for key in ("path_tolerance", "goal_tolerance"):
        if key in tolerances:
            setattr(goal, key, [JointTolerance(name=n, position=tolerances[key]) for n in robot.joint_names])
    goal.goal_time_tolerance = Duration(sec=1)
    return goal


def _run(graph, client, goal, cancel_after_s=None):
    """(accepted, result, status, feedbacks)."""
    feedbacks = []
    sent = client.send_goal_async(goal, feedback_callback=lambda f: feedbacks.append(f.feedback))
    assert graph.spin_until(sent.done, 30.0)
    handle = sent.result()
    if not handle.accepted:
        return False, None, None, feedbacks
    if cancel_after_s is not None:
        graph.spin_until_sim(graph.sim_ns() + round(cancel_after_s * 1e9))
        cancelled = handle.cancel_goal_async()
        assert graph.spin_until(cancelled.done, 30.0)
    result = handle.get_result_async()
    assert graph.spin_until(result.done, 120.0), "no result"
    return True, result.result().result, result.result().status, feedbacks


def _lift(value=0.15):
    lift = np.zeros(16)
    lift[[8, 10]] = value
    return lift


def test_a_goal_is_tracked_to_its_end_with_feedback(rig, robot):
    from action_msgs.msg import GoalStatus

    graph, client = rig
    q0 = graph.measured()
    accepted, result, status, feedbacks = _run(graph, client, _goal(robot, q0, _lift(), goal_tolerance=0.02))
    assert accepted and status == GoalStatus.STATUS_SUCCEEDED and result.error_code == 0, result.error_string
    assert len(feedbacks) >= 10  # 10 Hz of sim time over 2 s
    assert feedbacks[-1].joint_names == list(robot.joint_names)
    np.testing.assert_allclose(graph.measured(), q0 + _lift(), atol=0.02)
    back = _run(graph, client, _goal(robot, graph.measured(), -_lift(), goal_tolerance=0.02))
    assert back[1].error_code == 0


@pytest.mark.parametrize("case, code", [("unknown joint", -2), ("a joint twice", -2), ("times go back", -1),
                                        ("in the past", -3), ("beyond the limits", -1)])
def test_bad_goals_get_the_jtc_error_codes(rig, robot, case, code):
    from action_msgs.msg import GoalStatus

    graph, client = rig
    q0 = graph.measured()
    if case == "unknown joint":
        goal = _goal(robot, q0, _lift(), names=list(robot.joint_names[:15]) + ["joint_99"])
    elif case == "a joint twice":
        goal = _goal(robot, q0, _lift(), names=list(robot.joint_names[:15]) + ["joint_1"])
    elif case == "times go back":
        goal = _goal(robot, q0, _lift(), times=[0.0, 0.5, 1.0])
        points = goal.trajectory.points
        points[1].time_from_start, points[2].time_from_start = points[2].time_from_start, points[1].time_from_start
    elif case == "in the past":
        goal = _goal(robot, q0, _lift(), stamp_ns=max(graph.sim_ns() - 5_000_000_000, 1))
    else:
        goal = _goal(robot, q0, _lift(3.0))
    accepted, result, status, _ = _run(graph, client, goal)
    assert accepted and status == GoalStatus.STATUS_ABORTED
    assert result.error_code == code and result.error_string, (result.error_code, result.error_string)


def test_a_path_tolerance_fault_holds_the_robot(rig, robot):
    graph, client = rig
    q0 = graph.measured()
    _, result, _, _ = _run(graph, client, _goal(robot, q0, _lift(0.3), path_tolerance=1e-5))
    assert result.error_code == -4 and "path tolerance" in result.error_string
    graph.spin_until_sim(graph.sim_ns() + 500_000_000)
    held = graph.measured()
    graph.spin_until_sim(graph.sim_ns() + 500_000_000)
    np.testing.assert_allclose(graph.measured(), held, atol=5e-3)
    _run(graph, client, _goal(robot, held, q0 - held, goal_tolerance=0.02))  # back for the next test


def test_a_cancel_stops_the_robot_where_it_is(rig, robot):
    from action_msgs.msg import GoalStatus

    graph, client = rig
    q0 = graph.measured()
    accepted, result, status, _ = _run(graph, client, _goal(robot, q0, _lift(0.3), duration=4.0), cancel_after_s=2.0)
    assert accepted and status == GoalStatus.STATUS_CANCELED, (status, result.error_string)
    graph.spin_until_sim(graph.sim_ns() + 500_000_000)
    q = graph.measured()
    assert 0.03 < (q - q0)[8] < 0.27  # stopped part of the way (half way: 0.15)
    _run(graph, client, _goal(robot, q, q0 - q, goal_tolerance=0.02))
