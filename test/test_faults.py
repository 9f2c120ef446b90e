"""The faults of doc/faults.md over DDS (findings 1, 2, 4 and 5): the sim and planner
nodes as real processes on an isolated ROS domain (finding 3, goals from measured states, is
test_goal_sequence.py; the watchdog and sphere culling are test_robustness_core.py).

Every wait is on a condition with a generous timeout: the machine is a loaded 2-core VM.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
import rclpy  # noqa: F401,E402  (ROS is installed wherever the suite runs: never skipped)
from trajectory_msgs.msg import JointTrajectory

from ros_env import isolated_domain, spin_until  # noqa: E402
from ros_system import REPLY_S, START_S, Graph, System  # noqa: E402
from snake_head_msgs_py import joint_trajectory_to_msg, ns_from_time  # noqa: E402
from snake_head_msgs_py.execution_event import REFUSED  # noqa: E402
from snake_head_msgs_py.joint_trajectory import joint_trajectory_from_msg  # noqa: E402
from snake_head_planner.discretize.discretization import rest_joint_positions  # noqa: E402
from snake_head_planner.model.kinematics import chain_points  # noqa: E402

pytestmark = pytest.mark.ros  # every test here starts ROS nodes or rclpy

README_GOAL = ([-0.1, 0.1, 0.45], [0.0, 1.0, 1.0])
GOAL_B = ([-0.35, 0.15, 0.55], [0.0, 1.0, 1.0])
FIRST_POINT_TOL = 0.01  # rad, a new trajectory starts at the measured state


@pytest.fixture
def system(tmp_path):
    with isolated_domain(tmp_path / "ros_log") as (domain, env):
        graph = Graph(domain)
        system = System(env, tmp_path, graph)
        try:
            yield system
        finally:
            system.close()
            graph.close()


def _first_point(msg: JointTrajectory) -> tuple[np.ndarray, np.ndarray]:
    traj = joint_trajectory_from_msg(msg)
    return traj.positions[0], traj.velocities[0]


_STREAM_CAP_S = 120.0  # s wall: a stream that has moved nothing by then holds its plans back


def _max_speed(msgs) -> float:
    return max(float(np.abs(np.array(m.velocity)).max()) for m in msgs)


def test_finding_1_a_restarted_sim_gets_a_trajectory_from_its_own_state(system, robot):
    g = system.graph
    system.start_sim()
    system.start_planner()
    first = g.plan(*README_GOAL)
    assert first.level == "OK", first.message
    assert g.spin_until(lambda: g.trajectories, REPLY_S)
    g.spin_for(1.0)  # moving
    system.kill("sim")
    last_stamp = ns_from_time(g.joint_states[-1].header.stamp)
    system.start_sim()  # its clock starts at 0 again
    assert g.spin_until(lambda: ns_from_time(g.joint_states[-1].header.stamp) < last_stamp, START_S)
    g.spin_for(0.5)
    n_traj = len(g.trajectories)
    status = g.plan(*README_GOAL)
    assert status.level == "OK", status.message
    assert status.values["spliced"] == 0.0 and status.values["state_stamp_s"] < last_stamp * 1e-9
    assert g.spin_until(lambda: len(g.trajectories) > n_traj, REPLY_S)
    q0, qd0 = _first_point(g.trajectories[-1])
    rest = rest_joint_positions(robot)
    assert np.abs(q0 - g.measured()).max() < FIRST_POINT_TOL + 0.01  # the robot barely moves at rest
    assert np.abs(q0 - rest).max() < 0.02 and np.abs(qd0).max() < 0.01  # from the new sim, at rest
    start = g.n_joint_states
    g.spin_for(3.0)
    # nothing flung (the issue: 100 rad/s, the CoM 300 m away): planned at 1 rad/s, but a trajectory
    # delivered later than replan_lead under load starts with a catch-up the gate admits up to the
    # robot's 3 rad/s, which the PD may overshoot; the watchdog's 3x is the hard line
    assert _max_speed(g.joint_states_since(start)) < 3.0 * robot.velocity_limit
    assert all(s.stable for s in list(g.stability)[-20:])


def test_finding_2_an_impossible_trajectory_is_refused_and_the_sim_holds(system, robot):
    g = system.graph
    system.start_sim()
    assert g.spin_until(lambda: g.trajectory_pub.get_subscription_count() > 0, START_S)
    start = g.n_joint_states
    for sign in (1.0, -1.0):
        g.trajectory_pub.publish(joint_trajectory_to_msg(robot.joint_names, [0.01],
                                                          [sign * 0.99 * robot.upper_limits]))
        g.spin_for(1.0)
    refused = lambda: [e for e in g.sim_events if e.event == REFUSED]  # noqa: E731
    assert g.spin_until(lambda: len(refused()) == 2, REPLY_S)  # each one answered on sim_status
    assert all("beyond the robot's 3 rad/s" in e.message for e in refused())
    g.spin_for(1.0)
    assert _max_speed(g.joint_states_since(start)) < 0.1
    np.testing.assert_allclose(g.measured(), rest_joint_positions(robot), atol=0.01)
    assert all(s.stable for s in list(g.stability)[-20:])
    log = (system.tmp / "sim_node_1.log").read_text(errors="replace")
    # the log is throttled by reason (one line a second): the second may be counted, not printed
    assert 1 <= log.count("rejected joint trajectory") <= 2 and "beyond the robot's 3 rad/s" in log


def test_finding_4_a_100_hz_goal_stream_moves_the_robot_and_logs_little(system, robot):
    """A 100 Hz goal stream commits motions while it runs (rather than hold every plan back until
    it stops): the stream goes on until the robot has moved 0.3 rad on two committed
    trajectories, however slowly this machine plans and simulates (at most _STREAM_CAP_S)."""
    g = system.graph
    system.start_sim()
    system.start_planner()
    rate = 100.0
    a, b = np.array(README_GOAL[0]), np.array(GOAL_B[0])
    start, ids = time.monotonic(), []
    js0 = g.measured()
    moved = lambda: float(np.abs(g.measured() - js0).max())  # noqa: E731
    k = 0
    while (now := time.monotonic() - start) < _STREAM_CAP_S and not (len(g.trajectories) >= 2 and moved() > 0.3):
        if now >= k / rate:
            goal = a + (b - a) * min(now / 6.0, 1.0)  # dragged to B over 6 s, then held there
            ids.append(g.send_goal(goal, README_GOAL[1]))
            last_goal = goal
            k += 1
        g.executor.spin_once(timeout_sec=0.002)
    elapsed = time.monotonic() - start
    assert len(g.trajectories) >= 2 and moved() > 0.3, (
        f"after {elapsed:.0f} s of the stream: {len(g.trajectories)} trajectories, moved {moved():.2f} rad")
    assert k >= 0.8 * rate * elapsed  # the goals kept coming all along
    last = g.status_for(ids[-1], 60.0)
    assert last.level == "OK" and last.values["outcome"] == "planned", last.message
    assert g.spin_until(lambda: any(s.goal_id == ids[-1] and s.values["outcome"] == "accepted" for s in g.statuses),
                        REPLY_S)
    accepted = next(s for s in g.statuses if s.goal_id == ids[-1] and s.values["outcome"] == "accepted")
    g.spin_until_sim(round((accepted.values["end_s"] + 2.0) * 1e9))  # its end in sim time, as the sim said
    tip = chain_points(robot, g.measured())[-1]
    assert np.linalg.norm(tip - last_goal) < 0.03  # reached the latest goal
    superseded = [line for line in system.planner_log().splitlines() if "superseded" in line]
    assert len(superseded) <= 2 * elapsed + 10, f"{len(superseded)} superseded log lines in {elapsed:.0f} s"


def test_finding_5_no_sim_or_a_restarted_planner_never_plans_from_an_assumed_pose(system, robot):
    g = system.graph
    system.start_planner()  # no sim at all
    refused = g.status_for(g.send_goal(*README_GOAL))
    assert refused.level == "ERROR" and refused.values["reason_code"] == "no_state", refused.message
    system.start_sim()
    raised = g.plan(*README_GOAL)
    assert raised.level == "OK", raised.message
    assert g.spin_until(lambda: g.trajectories, REPLY_S)
    g.spin_until_trajectory_end(g.trajectories[-1], 1.0)  # in sim time: a loaded machine runs the sim slower
    q_raised = g.measured()
    assert np.abs(q_raised - rest_joint_positions(robot)).max() > 0.3
    system.kill("planner")
    system.start_planner()
    n_traj = len(g.trajectories)
    status = g.plan(*GOAL_B)  # right after the restart: refused (no state yet) or planned from the robot
    assert status.level == "OK", status.message
    assert g.spin_until(lambda: len(g.trajectories) > n_traj, REPLY_S)
    q0, _ = _first_point(g.trajectories[-1])
    assert np.abs(q0 - q_raised).max() < FIRST_POINT_TOL + 0.01
    system.kill("sim")
    g.spin_for(1.5)  # beyond max_state_age (0.5 s)
    stale = g.status_for(g.send_goal(*README_GOAL))
    assert stale.level == "ERROR" and stale.values["reason_code"] == "no_state", stale.message
    assert "no joint state from the robot for" in stale.message


def test_a_watchdog_trip_is_reported_once_on_sim_status(tmp_path, robot):
    """The node side of the physics watchdog (the core is test_robustness_core.py): a joint
    flung to 100 rad/s in the running node gives one ERROR status with the state it reset to."""
    import pybullet
    from diagnostic_msgs.msg import DiagnosticStatus
    from rclpy.executors import SingleThreadedExecutor

    from snake_head_msgs_py import qos
    from snake_head_sim.node.sim_node import SimNode

    with isolated_domain(tmp_path / "ros_log") as (domain, _):
        rclpy.init(domain_id=domain)
        try:
            sim, listener = SimNode(), rclpy.create_node("watchdog_test")
            got: list = []
            listener.create_subscription(DiagnosticStatus, "/snake_head/sim_status", got.append, qos.PLAN_STATUS_QOS)
            executor = SingleThreadedExecutor()
            executor.add_node(sim)
            executor.add_node(listener)
            assert spin_until(executor, lambda: sim._sim.time > 0.3, 20.0)
            pybullet.resetJointState(sim._sim.world.body, 9, 0.3, 100.0, physicsClientId=sim._sim.world.client)
            assert spin_until(executor, lambda: got, 20.0)
            spin_until(executor, lambda: False, 0.5)
            assert len(got) == 1 and got[0].level == DiagnosticStatus.ERROR
            assert "joint_10 at 100 rad/s" in got[0].message and "reset the robot" in got[0].message
            values = {kv.key: kv.value for kv in got[0].values}
            reset_to = np.array(values["reset_to"].split(), dtype=float)
            np.testing.assert_allclose(reset_to, rest_joint_positions(robot), atol=0.01)
            np.testing.assert_allclose(sim._sim.joint_states().positions, reset_to, atol=0.01)
            sim.destroy_node()
            listener.destroy_node()
        finally:
            rclpy.try_shutdown()
