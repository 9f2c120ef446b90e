"""The planner node as a real process on an isolated ROS domain: goals in, trajectories out.

Each test starts ``python -m snake_head_planner.node.planner_node`` with its own ROS_DOMAIN_ID,
feeds joint states from the test, publishes goals and checks what comes back.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np
import pytest
import rclpy  # noqa: E402  (ROS is installed wherever the suite runs: never skipped)
from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from quintic import quintic_at  # noqa: E402
from ros_env import isolated_domain, spin_until, stop_process  # noqa: E402
from snake_head_msgs_py import qos, topics  # noqa: E402
from snake_head_msgs_py.execution_event import ExecutionEvent, execution_event_to_msg  # noqa: E402
from snake_head_msgs_py.geometry import base_pose_to_msg  # noqa: E402
from snake_head_msgs_py.goal import goal_to_msg  # noqa: E402
from snake_head_msgs_py.joint_state import joint_state_to_msg  # noqa: E402
from snake_head_msgs_py.joint_trajectory import joint_trajectory_from_msg  # noqa: E402
from snake_head_msgs_py.obstacles import Sphere, spheres_to_marker_array  # noqa: E402
from snake_head_msgs_py.plan_markers import plan_markers_from_msg  # noqa: E402
from snake_head_msgs_py.plan_status import plan_status_from_msg  # noqa: E402
from snake_head_msgs_py.stamps import ns_from_time  # noqa: E402
from snake_head_planner.discretize.discretization import rest_joint_positions  # noqa: E402
from snake_head_planner.model.kinematics import chain_points, link_frames  # noqa: E402
from snake_head_planner.model.robot import load_robot  # noqa: E402
from snake_head_planner.motion.plan import plan_head_pose  # noqa: E402
from snake_head_planner.node.throttle import DEFAULT_PERIOD_S as THROTTLE_S  # noqa: E402

pytestmark = pytest.mark.ros  # every test here starts ROS nodes or rclpy

MATCH_TIMEOUT = 60.0  # s, discovery sometimes takes 3 s; the node imports scipy and lifts the rest pose first
REPLY_TIMEOUT = 30.0  # s for a plan status or trajectory (a busy machine plans 4x slower)
V_LIMIT, A_LIMIT = 1.0, 2.0  # rad/s, rad/s^2: config/planner.yaml defaults
RATE_TOL = 1e-6  # relative, float noise of the spline

# A raised, valid start configuration and goals reachable from it (see test_trajectory.py).
START_GOAL = ([-0.1, 0.1, 0.45], [0.0, 1.0, 1.0])
GOAL_B = ([-0.35, 0.15, 0.55], [0.0, 1.0, 1.0])
GOAL_C = ([-0.15, 0.2, 0.25], [0.0, 1.0, 0.0])
GOAL_D = ([-0.1, -0.1, 0.55], [0.0, 0.0, 1.0])

@pytest.fixture(scope="module")
def robot():
    return load_robot()


@pytest.fixture(scope="module")
def start_q(robot):
    plan = plan_head_pose(robot, *START_GOAL)
    assert plan.ok
    return plan.q


class Harness:
    """The test's side of the graph: publishers of goals, joint states, obstacles; subscribers of the rest."""

    def __init__(self, domain: int, robot, env: dict) -> None:
        self.robot, self.domain, self.env = robot, domain, env
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("planner_test", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.goal_pub = self.node.create_publisher(PoseStamped, topics.GOAL, qos.GOAL_QOS)
        self.joint_pub = self.node.create_publisher(JointState, topics.JOINT_STATES, qos.JOINT_STATES_QOS)
        self.obstacle_pub = self.node.create_publisher(MarkerArray, topics.OBSTACLES, qos.OBSTACLES_QOS)
        self.base_pub = self.node.create_publisher(PoseStamped, topics.BASE_POSE, qos.BASE_POSE_QOS)
        self.base_pose = None  # (4, 4) link_1 frame published with every joint state, once set
        self.trajectories: list[JointTrajectory] = []
        self.statuses: list = []
        self.paths: list[Path] = []
        self.markers: list[MarkerArray] = []
        self.subs = [
            self.node.create_subscription(JointTrajectory, topics.JOINT_TRAJECTORY, self._on_trajectory,
                                          qos.JOINT_TRAJECTORY_QOS),
            self.node.create_subscription(DiagnosticStatus, topics.PLAN_STATUS,
                                          lambda m: self.statuses.append(plan_status_from_msg(m)), qos.PLAN_STATUS_QOS),
            self.node.create_subscription(Path, topics.BACKBONE, self.paths.append, qos.BACKBONE_QOS),
            self.node.create_subscription(MarkerArray, topics.PLAN_MARKERS, self.markers.append, qos.PLAN_MARKERS_QOS),
        ]
        self.sim_status_pub = self.node.create_publisher(DiagnosticStatus, topics.SIM_STATUS, qos.SIM_STATUS_QOS)
        self.refuse = 0  # the fake robot refuses this many of the next trajectories
        self._stamp = time.time_ns()
        self._joint_state = None
        self._following = None  # (decoded trajectory, stamp ns) the fake robot executes
        self.node.create_timer(0.02, self._republish)

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        """Record it; once joint states are being sent, execute it perfectly, as a sim would, and
        answer it on sim_status (accepted, or refused while ``refuse`` > 0)."""
        self.trajectories.append(msg)
        if self._joint_state is None:
            return
        stamp = ns_from_time(msg.header.stamp)
        if self.refuse > 0:
            self.refuse -= 1
            event = ExecutionEvent("refused", stamp, time.time_ns(), "rejected joint trajectory, holding on: test")
        else:
            self._following = (joint_trajectory_from_msg(msg, self.robot.joint_names), stamp)
            event = ExecutionEvent("accepted", stamp, time.time_ns(), "tracking", stamp, stamp + 1)
        self.sim_status_pub.publish(execution_event_to_msg(event, "sim_node"))

    def spin_until(self, predicate, timeout: float = REPLY_TIMEOUT) -> bool:
        return spin_until(self.executor, predicate, timeout, step=0.02)

    def wait_matched(self) -> None:
        ok = self.spin_until(lambda: self.goal_pub.get_subscription_count() > 0
                             and self.joint_pub.get_subscription_count() > 0
                             and self.subs[0].get_publisher_count() > 0
                             and self.subs[1].get_publisher_count() > 0
                             and self.sim_status_pub.get_subscription_count() > 0, MATCH_TIMEOUT)
        assert ok, "the planner node did not show up on the graph"

    def send_joint_state(self, q, names=None) -> None:
        """Publish this joint state from now on at 50 Hz, as a sim would, and give the node
        half a second of them before the next goal (messages on two topics have no order)."""
        names = self.robot.joint_names if names is None else names
        self._following = None
        self._joint_state = joint_state_to_msg(names, q, np.zeros(len(q)))
        self._republish()
        self.spin_until(lambda: False, 0.5)

    def _republish(self) -> None:
        if self._following is not None:
            traj, stamp = self._following
            t = min(max((time.time_ns() - stamp) * 1e-9, 0.0), traj.times_s[-1])
            q, qd, _ = _hermite(traj, t)
            self._joint_state = joint_state_to_msg(self.robot.joint_names, q, qd)
        if self._joint_state is not None:
            self.joint_pub.publish(self._joint_state)
            if self.base_pose is not None:
                self.base_pub.publish(base_pose_to_msg(self.base_pose))

    def send_goal(self, position, tangent, frame_id: str = "world") -> str:
        self._stamp += 1_000_000
        self.goal_pub.publish(goal_to_msg(position, tangent, self._stamp, frame_id))
        return str(self._stamp)

    def send_raw_goal(self, msg: PoseStamped) -> str:
        self._stamp += 1_000_000
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(self._stamp, 1_000_000_000)
        self.goal_pub.publish(msg)
        return str(self._stamp)

    def status_for(self, goal_id: str, timeout: float = REPLY_TIMEOUT):
        found = lambda: [s for s in self.statuses if s.goal_id == goal_id]  # noqa: E731
        assert self.spin_until(lambda: bool(found()), timeout), f"no plan status for goal {goal_id}"
        return found()[0]

    def close(self) -> None:
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def harness(robot, tmp_path, request):
    """A planner node (its parameters: ``request.param``, a dict, when parametrized indirectly)."""
    overrides = [a for k, v in getattr(request, "param", {}).items() for a in ("-p", f"{k}:={v}")]
    ros_args = ["--ros-args", *overrides] if overrides else []
    with isolated_domain(tmp_path / "ros_log") as (domain, env):
        with open(tmp_path / "planner_node.log", "w") as log:
            child = subprocess.Popen([sys.executable, "-m", "snake_head_planner.node.planner_node", *ros_args],
                                     env=env, stdout=log, stderr=subprocess.STDOUT)
            h = None
            try:
                h = Harness(domain, robot, env)
                h.wait_matched()
                yield h
            finally:
                if h is not None:
                    h.close()
                stop_process(child)
        if os.environ.get("SNAKE_HEAD_TEST_VERBOSE"):
            print((tmp_path / "planner_node.log").read_text(errors="replace"))


def _hermite(traj, t: float):
    """Position, velocity and acceleration (16,) of a decoded trajectory at ``t`` s as a joint
    trajectory controller samples it."""
    return quintic_at(traj.times_s, traj.positions, traj.velocities, traj.accelerations, t)


def _check_trajectory(robot, msg: JointTrajectory):
    """Decode and check the invariants every published trajectory keeps; returns the decoded data."""
    assert list(msg.joint_names) == list(robot.joint_names)
    traj = joint_trajectory_from_msg(msg, robot.joint_names)  # strictly increasing times, finite values
    assert traj.velocities is not None and traj.accelerations is not None
    assert traj.times_ns[0] == 0 and traj.times_s.size >= 2
    assert np.all(traj.positions <= robot.upper_limits) and np.all(traj.positions >= robot.lower_limits)
    assert np.abs(traj.velocities).max() <= V_LIMIT * (1 + RATE_TOL)
    assert np.abs(traj.accelerations).max() <= A_LIMIT * (1 + RATE_TOL)
    np.testing.assert_array_equal(traj.velocities[-1], 0.0)
    np.testing.assert_array_equal(traj.accelerations[-1], 0.0)
    # continuity: consecutive points agree with their rates (Euler-Maclaurin: trapezoid + end correction)
    dt = np.diff(traj.times_s)[:, None]
    np.testing.assert_allclose(np.diff(traj.positions, axis=0), 0.5 * (traj.velocities[1:] + traj.velocities[:-1]) * dt
                               + (traj.accelerations[:-1] - traj.accelerations[1:]) * dt**2 / 12, atol=1e-4)
    # what a controller interpolates between the points stays within the limits too
    between = (traj.times_s[:-1, None] + dt * np.array([0.2, 0.4, 0.6, 0.8])).ravel()
    dense = np.array([_hermite(traj, t) for t in between])
    assert np.abs(dense[:, 1]).max() <= V_LIMIT * 1.02 and np.abs(dense[:, 2]).max() <= A_LIMIT * 1.05
    return traj


def _spliced(old, new_msg, old_msg):
    """The old trajectory's state at the new one's start (its stamp) and the new one's first point."""
    switch = (ns_from_time(new_msg.header.stamp) - ns_from_time(old_msg.header.stamp)) * 1e-9
    assert 0.0 < switch < old.times_s[-1]
    return _hermite(old, switch)


def _head_tip(robot, q):
    return chain_points(robot, q)[-1]


def test_goal_from_the_joint_state_gives_a_checked_trajectory(harness, robot, start_q):
    harness.send_joint_state(start_q)
    goal_id = harness.send_goal(*GOAL_B)
    status = harness.status_for(goal_id)
    assert status.level == "OK", status.message
    assert status.values["outcome"] == "planned"
    for key in ("discretization_error", "method", "energy_max", "stability_margin", "planning_ms", "head_error_m"):
        assert key in status.values
    assert status.values["stability_margin"] > 0.0
    assert harness.spin_until(lambda: harness.trajectories and harness.paths and harness.markers)
    traj = _check_trajectory(robot, harness.trajectories[-1])
    assert ns_from_time(harness.trajectories[-1].header.stamp) > 0  # the clock time of its t = 0
    np.testing.assert_allclose(traj.positions[0], start_q, atol=1e-9)
    np.testing.assert_allclose(traj.velocities[0], 0.0, atol=1e-9)
    tip_error = np.linalg.norm(_head_tip(robot, traj.positions[-1]) - GOAL_B[0])
    assert tip_error <= status.values["head_error_m"] + 1e-6
    assert abs(traj.times_s[-1] - status.values["duration_s"]) < 1e-6
    path = harness.paths[-1]
    assert path.header.frame_id == "world" and len(path.poses) > 10
    np.testing.assert_allclose([path.poses[-1].pose.position.x, path.poses[-1].pose.position.y,
                                path.poses[-1].pose.position.z], GOAL_B[0], atol=1e-9)
    shown = plan_markers_from_msg(harness.markers[-1])
    np.testing.assert_allclose(shown["control_points"][-1], GOAL_B[0], atol=1e-9)  # P4 = the goal
    np.testing.assert_allclose(shown["backbone"][-1], GOAL_B[0], atol=1e-9)
    assert shown["links"].shape == (18, 3)
    assert np.linalg.norm(shown["links"][-1] - GOAL_B[0]) <= status.values["head_error_m"] + 1e-6


def test_a_goal_is_aimed_from_the_measured_base_pose(harness, robot, start_q):
    # the base slips ~1 deg over the demo; the goal is in the world, not on the model
    yaw = np.radians(2.0)
    measured = np.eye(4)
    measured[:2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
    measured[:2, 3] = (0.003, -0.002)
    measured = measured @ robot.tail_frame
    harness.base_pose = measured
    harness.send_joint_state(start_q)
    goal_id = harness.send_goal(*GOAL_B)
    status = harness.status_for(goal_id)
    assert status.level == "OK", status.message
    assert "deg from its modelled pose" in status.message
    assert status.values["base_yaw_rad"] == pytest.approx(-yaw, abs=1e-9)
    assert harness.spin_until(lambda: harness.trajectories and harness.paths)
    traj = _check_trajectory(robot, harness.trajectories[-1])
    tip = chain_points(robot, traj.positions[-1], measured)[-1]  # the robot where it is
    assert np.linalg.norm(tip - GOAL_B[0]) <= status.values["head_error_m"] + 1e-6
    assert np.linalg.norm(_head_tip(robot, traj.positions[-1]) - GOAL_B[0]) > 5e-3  # the model's would miss
    last = harness.paths[-1].poses[-1].pose.position  # the backbone is shown in the world
    np.testing.assert_allclose([last.x, last.y, last.z], GOAL_B[0], atol=1e-9)
    bad = measured.copy()
    bad[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]  # on its side
    harness.base_pose = bad
    assert harness.spin_until(lambda: any("base pose refused" in s.message for s in harness.statuses))


def test_a_motion_that_ends_off_the_goal_is_re_aimed_once(harness, robot, start_q):
    # the base slips while the raised part moves; only a plan made after the motion sees it
    harness.send_joint_state(start_q)
    goal_id = harness.send_goal(*GOAL_B)
    assert harness.status_for(goal_id).level == "OK"
    assert harness.spin_until(lambda: len(harness.trajectories) == 1)
    slipped = np.eye(4)
    slipped[:2, 3] = (0.006, 0.0)  # the whole robot 6 mm along x (> the 3 mm correction_tolerance)
    harness.base_pose = slipped @ robot.tail_frame  # the fake robot now executes it perfectly, 6 mm off
    duration = joint_trajectory_from_msg(harness.trajectories[0]).times_s[-1]
    corrected = lambda: [s for s in harness.statuses if s.goal_id == goal_id and "correction" in s.values]  # noqa: E731
    assert harness.spin_until(corrected, duration + REPLY_TIMEOUT), [s.message for s in harness.statuses]
    status = corrected()[0]
    assert status.level == "OK" and status.values["missed_by_m"] == pytest.approx(0.006, abs=2e-3)
    assert "corrected (the head ended" in status.message
    assert harness.spin_until(lambda: len(harness.trajectories) == 2)
    final = joint_trajectory_from_msg(harness.trajectories[1], robot.joint_names).positions[-1]
    tip = chain_points(robot, final, harness.base_pose)[-1]
    assert np.linalg.norm(tip - GOAL_B[0]) <= status.values["head_error_m"] + 1e-6
    # once only: the second motion ends on the goal and nothing more is sent
    assert not harness.spin_until(lambda: len(harness.trajectories) > 2,
                                  joint_trajectory_from_msg(harness.trajectories[1]).times_s[-1] + 2.0)


def test_without_joint_states_a_goal_is_refused_never_planned_from_rest(harness, robot):
    # planned from an assumed rest pose it would say "OK planned" for a robot that may be anywhere
    goal_id = harness.send_goal(*START_GOAL)
    status = harness.status_for(goal_id, timeout=20.0)
    assert status.level == "ERROR" and status.values["reason_code"] == "no_state", status.message
    assert "no joint state from the robot for" in status.message
    harness.send_joint_state(rest_joint_positions(robot))
    goal_id = harness.send_goal(*START_GOAL)
    status = harness.status_for(goal_id, timeout=20.0)
    assert status.level == "OK", status.message
    assert 0.0 <= status.values["state_age_s"] <= 0.5  # max_state_age of config/planner.yaml
    assert harness.spin_until(lambda: harness.trajectories)
    traj = _check_trajectory(robot, harness.trajectories[-1])
    np.testing.assert_allclose(traj.positions[0], rest_joint_positions(robot), atol=1e-9)


def test_a_goal_from_rest_that_the_head_path_refuses_gets_a_joint_space_trajectory(harness, robot):
    """From the measured rest pose the straight head path to GOAL_B tips the robot (unstable):
    the node plans in joint space (OMPL) and publishes a checked trajectory to the goal."""
    rest = rest_joint_positions(robot)
    harness.send_joint_state(rest)
    goal_id = harness.send_goal(*GOAL_B)
    status = harness.status_for(goal_id, timeout=30.0)
    assert status.level == "OK", status.message
    assert status.values["motion"] == "joint_space" and status.values["joint_space_ms"] > 0.0
    assert harness.spin_until(lambda: harness.trajectories)
    traj = _check_trajectory(robot, harness.trajectories[-1])
    np.testing.assert_allclose(traj.positions[0], rest, atol=1e-9)
    assert np.linalg.norm(_head_tip(robot, traj.positions[-1]) - GOAL_B[0]) <= 1e-3 + 1e-9


@pytest.mark.parametrize("harness", [{}, {"frame_prefix": "robot1/"}], indirect=True, ids=["", "frame_prefix"])
def test_a_goal_in_a_link_frame_is_the_same_goal_in_world(harness, robot, start_q, request):
    """A head goal given in link_1's frame (a frame of the suite's TF tree, with the node's
    frame_prefix) is placed by the measured state: the backbone ends where the same goal given in
    world does; a link name without the prefix, or no link, is refused naming the frames."""
    prefix = request.node.callspec.params["harness"].get("frame_prefix", "")
    harness.send_joint_state(start_q)
    f = link_frames(robot, start_q)[0]  # link_1 in world (the modelled base: no base pose sent)
    position = f[:3, :3].T @ (np.asarray(GOAL_B[0]) - f[:3, 3])
    tangent = f[:3, :3].T @ np.asarray(GOAL_B[1], dtype=float)
    status = harness.status_for(harness.send_goal(position, tangent, frame_id=f"{prefix}link_1"))
    assert status.level == "OK", status.message
    assert harness.spin_until(lambda: harness.paths)
    end = harness.paths[-1].poses[-1].pose.position
    np.testing.assert_allclose([end.x, end.y, end.z], GOAL_B[0], atol=1e-9)
    for wrong in ["link_99"] + (["link_1"] if prefix else []):
        status = harness.status_for(harness.send_goal(position, tangent, frame_id=wrong))
        assert status.values["reason_code"] == "bad_input" and f"{wrong!r}" in status.message, status.message
        assert f"{prefix}link_17" in status.message


def test_bad_input_is_refused_and_the_node_keeps_serving(harness, robot, start_q):
    harness.send_joint_state(start_q)
    nan_goal = goal_to_msg(GOAL_B[0], GOAL_B[1])
    nan_goal.pose.position.y = float("nan")
    inf_goal = goal_to_msg(GOAL_B[0], GOAL_B[1])
    inf_goal.pose.position.z = float("inf")
    zero_quaternion = goal_to_msg(GOAL_B[0], GOAL_B[1])
    zero_quaternion.pose.orientation.x = zero_quaternion.pose.orientation.y = 0.0
    zero_quaternion.pose.orientation.z = zero_quaternion.pose.orientation.w = 0.0
    expected = {
        harness.send_raw_goal(nan_goal): "finite",
        harness.send_raw_goal(inf_goal): "finite",
        harness.send_raw_goal(zero_quaternion): "quaternion",
        harness.send_goal(GOAL_B[0], GOAL_B[1], frame_id="map"): "frame",
    }
    for goal_id, word in expected.items():
        status = harness.status_for(goal_id)
        assert status.level == "ERROR" and word in status.message, status.message
        assert status.values["reason_code"] == "bad_input"
    far = harness.send_goal([2.0, 2.0, 0.5], [0.0, 0.0, 1.0])
    status = harness.status_for(far)
    assert status.level == "ERROR" and status.values["reason_code"] == "unreachable", status.message

    names = list(robot.joint_names)
    for bad_names, word in ((names[:-1] + ["joint_99"], "unknown"), (names[:-1], "missing")):
        # refusals of a stream are throttled by reason code, one a second whatever the words:
        # the second bad_input comes after that second
        harness.spin_until(lambda: False, THROTTLE_S + 0.1)
        before = len(harness.statuses)
        harness.joint_pub.publish(joint_state_to_msg(bad_names, start_q[: len(bad_names)]))
        assert harness.spin_until(lambda: len(harness.statuses) > before)
        status = harness.statuses[-1]
        assert status.level == "ERROR" and word in status.message, status.message
        harness.send_joint_state(start_q)  # a good message ends the run of bad ones

    assert not harness.trajectories
    goal_id = harness.send_goal(*GOAL_B)
    assert harness.status_for(goal_id).level == "OK"
    assert harness.spin_until(lambda: harness.trajectories)
    traj = _check_trajectory(robot, harness.trajectories[-1])
    np.testing.assert_allclose(traj.positions[0], start_q, atol=1e-9)


def test_a_goal_while_moving_splices_on_seamlessly(harness, robot, start_q):
    harness.send_joint_state(start_q)
    first = harness.send_goal(*GOAL_B)
    assert harness.status_for(first).level == "OK"
    assert harness.spin_until(lambda: len(harness.trajectories) == 1)
    second = harness.send_goal(*GOAL_C)
    status = harness.status_for(second)
    assert status.level == "OK", status.message
    assert harness.spin_until(lambda: len(harness.trajectories) == 2)
    old, new = (_check_trajectory(robot, m) for m in harness.trajectories)
    q, qd, _ = _spliced(old, *harness.trajectories[::-1])
    np.testing.assert_allclose(new.positions[0], q, atol=1e-7)
    np.testing.assert_allclose(new.velocities[0], qd, atol=1e-6)
    assert np.abs(qd).max() > 0.05  # it really was moving at the splice
    tip_error = np.linalg.norm(_head_tip(robot, new.positions[-1]) - GOAL_C[0])
    assert tip_error <= status.values["head_error_m"] + 1e-6


def test_a_burst_of_goals_does_not_queue(harness, robot, start_q):
    harness.send_joint_state(start_q)
    goals = [GOAL_B, GOAL_C, GOAL_D, GOAL_B, GOAL_C, GOAL_D]
    ids = [harness.send_goal(*g) for g in goals]
    statuses = [harness.status_for(i) for i in ids]
    assert statuses[-1].level == "OK" and statuses[-1].values["outcome"] == "planned"
    superseded = [s for s in statuses[:-1] if s.values["outcome"] == "superseded"]
    assert len(superseded) >= len(goals) - 2 and all(s.level == "WARN" for s in superseded)
    assert harness.spin_until(lambda: len(harness.trajectories) >= 1)
    harness.spin_until(lambda: False, 0.5)
    assert len(harness.trajectories) == sum(s.values["outcome"] == "planned" for s in statuses) <= 2
    last = _check_trajectory(robot, harness.trajectories[-1])
    tip_error = np.linalg.norm(_head_tip(robot, last.positions[-1]) - GOAL_D[0])
    assert tip_error <= statuses[-1].values["head_error_m"] + 1e-6


def test_a_trajectory_the_robot_refuses_is_replanned_once_then_reported(harness, robot, start_q):
    """The goal's statuses say what the robot did: refused, replanned once (from the state it is
    in), accepted; refused twice, the goal is refused executor_refused, and the planner never took
    either refused trajectory as running (the next goal starts from where the robot stands)."""
    harness.send_joint_state(start_q)
    harness.refuse = 1
    goal = harness.send_goal(*GOAL_B)
    outcomes = lambda g: [s.values["outcome"] for s in harness.statuses if s.goal_id == g]  # noqa: E731
    assert harness.spin_until(lambda: "accepted" in outcomes(goal)), outcomes(goal)
    assert outcomes(goal) == ["planned", "refused_by_robot", "planned", "accepted"]
    refused = next(s for s in harness.statuses if s.goal_id == goal and s.values["outcome"] == "refused_by_robot")
    assert refused.level == "WARN" and "replanning" in refused.message
    assert refused.values["reason_code"] == "executor_refused"
    assert harness.spin_until(lambda: len(harness.trajectories) == 2)
    retry = _check_trajectory(robot, harness.trajectories[1])
    np.testing.assert_allclose(retry.positions[0], start_q, atol=1e-9)  # not spliced onto the refused one
    harness.spin_until(lambda: False, 1.0)
    harness.send_joint_state(retry.positions[-1])
    harness.refuse = 2
    again = harness.send_goal(*GOAL_C)
    assert harness.spin_until(lambda: "refused" in outcomes(again)), outcomes(again)
    assert outcomes(again) == ["planned", "refused_by_robot", "planned", "refused"]
    final = [s for s in harness.statuses if s.goal_id == again][-1]
    assert final.level == "ERROR" and final.values["reason_code"] == "executor_refused"
    assert "refused the trajectory again" in final.message


def test_no_standing_start_while_the_robot_moves_on_a_motion_the_planner_did_not_send(harness, robot, start_q):
    """Joint states that move (0.3 rad/s on joint 9) with no trajectory of the planner's: the
    goal waits (no trajectory: a start "at rest" would ask the robot to jump), and is planned
    from where the robot stands once it stops."""
    moving = np.zeros(16)
    moving[8] = 0.3
    harness.send_joint_state(start_q)
    harness._joint_state = joint_state_to_msg(robot.joint_names, start_q, moving)
    harness.spin_until(lambda: False, 0.3)  # the moving states reach the planner first
    goal = harness.send_goal(*GOAL_B)
    harness.spin_until(lambda: False, 2.0)
    assert not harness.trajectories and not [s for s in harness.statuses if s.goal_id == goal]
    harness._joint_state = joint_state_to_msg(robot.joint_names, start_q, np.zeros(16))
    status = harness.status_for(goal)
    assert status.values["outcome"] == "planned", status.message
    assert harness.spin_until(lambda: len(harness.trajectories) == 1)
    traj = _check_trajectory(robot, harness.trajectories[0])
    np.testing.assert_allclose(traj.positions[0], start_q, atol=1e-9)
    np.testing.assert_array_equal(traj.velocities[0], 0.0)


def test_a_burst_of_1000_goals_gets_a_status_for_every_goal(harness, robot, start_q):
    """1,000 goals published in about a second: each goal id gets its status (superseded,
    planned or refused); none is lost in a history that drops its oldest."""
    harness.send_joint_state(start_q)
    ids = [harness.send_goal(*(GOAL_B, GOAL_C, GOAL_D)[k % 3]) for k in range(1000)]
    answered = lambda: {s.goal_id for s in harness.statuses} & set(ids)  # noqa: E731
    assert harness.spin_until(lambda: len(answered()) == len(ids), 60.0), f"{len(answered())} of {len(ids)}"
    first = {}
    for s in harness.statuses:
        first.setdefault(s.goal_id, s.values["outcome"])
    kinds = {first[i] for i in ids}
    assert kinds <= {"superseded", "planned", "refused"} and "superseded" in kinds


def test_an_obstacle_on_the_running_motion_replans_or_stops_it(harness, robot, start_q):
    harness.send_joint_state(start_q)
    goal_id = harness.send_goal(*GOAL_B)
    assert harness.status_for(goal_id).level == "OK"
    assert harness.spin_until(lambda: len(harness.trajectories) == 1)
    old = _check_trajectory(robot, harness.trajectories[0])
    harness.spin_until(lambda: False, 0.5)  # it starts replan_lead (0.3 s) after publishing: let it run
    # a sphere on the head's path near the end of the motion
    centre = _head_tip(robot, old.positions[int(0.8 * (old.times_s.size - 1))])
    before = len(harness.statuses)
    harness.obstacle_pub.publish(spheres_to_marker_array([Sphere(id=1, centre=centre, radius=0.03)], replace_all=True))
    assert harness.spin_until(lambda: len(harness.trajectories) == 2)
    replanned = lambda: [s for s in harness.statuses[before:] if s.goal_id == goal_id  # noqa: E731
                         and s.values["outcome"] in ("planned", "stopped", "refused")]
    assert harness.spin_until(lambda: bool(replanned()))
    status = replanned()[-1]
    assert status.values["outcome"] in ("planned", "stopped"), status.message
    new = _check_trajectory(robot, harness.trajectories[1])
    q, qd, _ = _spliced(old, *harness.trajectories[::-1])
    np.testing.assert_allclose(new.positions[0], q, atol=1e-7)
    np.testing.assert_allclose(new.velocities[0], qd, atol=1e-6)


def _goal_command(env: dict, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "snake_head_planner.cli.goal_command", *args], env=env,
                          capture_output=True, text=True, timeout=60)


def _goal_command_spinning(harness, *args: str) -> subprocess.CompletedProcess:
    """:func:`_goal_command` while the harness keeps publishing joint states (the planner
    refuses goals without a fresh one)."""
    proc = subprocess.Popen([sys.executable, "-m", "snake_head_planner.cli.goal_command", *args], env=harness.env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    harness.spin_until(lambda: proc.poll() is not None, 60.0)
    out, err = proc.communicate(timeout=10)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def test_goal_command_prints_the_status_and_exits_from_it(harness, start_q):
    harness.send_joint_state(start_q)
    ok = _goal_command_spinning(harness, "--position", *map(str, GOAL_B[0]), "--tangent", *map(str, GOAL_B[1]),
                       "--timeout", "20")
    assert ok.returncode == 0, ok.stderr
    assert ok.stdout.startswith("OK: planned") and "discretization_error" in ok.stdout
    assert "OK: the robot accepted the trajectory" in ok.stdout  # it waits for the robot's answer
    harness.refuse = 2  # the robot refuses the trajectory and its replan: the command says so
    no = _goal_command_spinning(harness, "--position", *map(str, GOAL_C[0]), "--tangent", *map(str, GOAL_C[1]),
                                "--timeout", "20")
    assert no.returncode == 1 and no.stdout.startswith("OK: planned"), no.stdout
    assert len(no.stderr.strip().splitlines()) == 1 and "refused the trajectory again" in no.stderr
    refused = _goal_command_spinning(harness, "--position", "2", "2", "0.5", "--tangent", "0", "0", "1",
                                     "--timeout", "20")
    assert refused.returncode == 1 and refused.stdout.startswith("ERROR:")
    assert len(refused.stderr.strip().splitlines()) == 1 and "unreachable" in refused.stderr


def test_goal_command_without_a_planner_fails_in_one_line(tmp_path):
    with isolated_domain(tmp_path / "ros_log") as (_, env):
        _goal_command_without_planner(env)


def _goal_command_without_planner(env: dict) -> None:
    result = _goal_command(env, "--position", "0", "0", "0.3", "--tangent", "0", "0", "1", "--timeout", "1")
    assert result.returncode == 1 and result.stderr.strip() == (
        "snake-head goal: no planner listening on /snake_head/goal after 1 s")
    zero = _goal_command(env, "--position", "0", "0", "0.3", "--tangent", "0", "0", "0", "--timeout", "1")
    assert zero.returncode == 1 and "tangent" in zero.stderr and len(zero.stderr.strip().splitlines()) == 1


def test_parameters_have_ranges_read_only_ones_and_take_effect(harness, robot, start_q):
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    client = AsyncParameterClient(harness.node, "planner_node")
    assert client.wait_for_services(timeout_sec=MATCH_TIMEOUT)

    def call(future):
        assert harness.spin_until(future.done)
        return future.result()

    described = call(client.describe_parameters(["joint_velocity_limit", "robot_file", "window"])).descriptors
    assert described[0].floating_point_range[0].to_value == 20.0 and "rad/s" in described[0].description
    assert described[1].read_only and described[2].integer_range[0].from_value == 1
    results = call(client.set_parameters([Parameter("joint_velocity_limit", value=50.0)])).results
    assert not results[0].successful  # outside its range
    results = call(client.set_parameters([Parameter("robot_file", value="/elsewhere.yaml")])).results
    assert not results[0].successful  # read-only
    results = call(client.set_parameters([Parameter("joint_velocity_limit", value=0.5)])).results
    assert results[0].successful
    harness.send_joint_state(start_q)
    goal_id = harness.send_goal(*GOAL_B)
    assert harness.status_for(goal_id).level == "OK"
    assert harness.spin_until(lambda: harness.trajectories)
    traj = joint_trajectory_from_msg(harness.trajectories[-1], robot.joint_names)
    assert 0.45 < np.abs(traj.velocities).max() <= 0.5 * (1 + RATE_TOL)
