"""sim_node as a real process on an isolated ROS domain: topics, tracking, ZMP, rejection, obstacles.

One node process serves the whole module (start-up and discovery cost seconds); the tests run
in order on it: outputs at t = 0, bad trajectories rejected while it holds, a slow head raise
tracked with the ZMP matching the contact centre of pressure, obstacles, then a lean that is
reported unstable before the robot tips.
"""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import rclpy  # noqa: E402  (ROS is installed wherever the suite runs: never skipped)
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64, Float64MultiArray  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from ros_env import isolated_domain, spin_until, stop_process  # noqa: E402
from snake_head_msgs_py import (  # noqa: E402  # noqa: E402
    Sphere,
    base_pose_from_msg,  # noqa: E402
    joint_trajectory_to_msg,
    ns_from_time,
    qos,
    robot_markers_from_msg,
    spheres_to_marker_array,
    stability_from_msg,
    topics,
)
from snake_head_msgs_py.execution_event import execution_event_from_msg, is_execution_event  # noqa: E402
from snake_head_planner.judge.stability import signed_margin  # noqa: E402
from snake_head_planner.model.kinematics import chain_points, link_centres, link_frames  # noqa: E402
from snake_head_planner.model.robot import load_robot  # noqa: E402
from snake_head_planner.motion.reference import JointReference, TrajectoryReference  # noqa: E402
from snake_head_sim.core.stability_window import envelope_distances

pytestmark = pytest.mark.ros  # every test here starts ROS nodes or rclpy

DISCOVERY_S = 30.0  # s, wait for publishers/subscribers to match (discovery can take ~3 s)
STARTUP_S = 60.0  # s, wall time for the node to start and publish its first joint state
NS = 1_000_000_000
POSE_A = [0.0, 0.8413, 0.0, 0.8413, 0.0, 0.8413, 0.0, -0.2212,
          1.3421, 0.0893, 0.4615, 0.6459, 0.6898, 0.5178, 0.2455, 0.1431]
POSE_B = [0.0, 0.8413, 0.0, 0.8413, 0.0, 0.8413, 0.0, 0.1299,
          1.5647, 0.0939, 0.1883, 0.3155, 0.2582, 0.7118, 0.3068, 0.4375]
RAISE_S = 4.0  # s sim, duration of the head raise
LEAD_S = 0.5  # s sim between the last clock seen and the trajectory's stamp
LEAN_S = 8.0  # s sim, duration of the lean forward that tips the robot


class Client:
    """The test's side of the graph: publishers, subscribers and a spin-until helper."""

    def __init__(self, domain: int) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("sim_node_test", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.joint_states: list[JointState] = []
        self.stability: list = []
        self.clock_ns = -1
        self.distances: list[float] = []
        self.markers: list[MarkerArray] = []
        self.sim_status: list = []
        self.base_poses: list = []
        n = self.node
        n.create_subscription(DiagnosticStatus, topics.SIM_STATUS, self.sim_status.append, qos.SIM_STATUS_QOS)
        n.create_subscription(PoseStamped, topics.BASE_POSE, self.base_poses.append, qos.BASE_POSE_QOS)
        n.create_subscription(MarkerArray, topics.ROBOT_MARKERS, self.markers.append, qos.ROBOT_MARKERS_QOS)
        n.create_subscription(JointState, topics.JOINT_STATES, self.joint_states.append, qos.JOINT_STATES_QOS)
        n.create_subscription(
            Float64MultiArray, topics.STABILITY, lambda m: self.stability.append(stability_from_msg(m)),
            qos.STABILITY_QOS
        )
        n.create_subscription(Clock, topics.CLOCK, self._on_clock, qos.CLOCK_QOS)
        n.create_subscription(
            Float64, topics.MIN_OBSTACLE_DISTANCE, lambda m: self.distances.append(m.data),
            qos.MIN_OBSTACLE_DISTANCE_QOS
        )
        self.trajectory = n.create_publisher(JointTrajectory, topics.JOINT_TRAJECTORY, qos.JOINT_TRAJECTORY_QOS)
        self.obstacles = n.create_publisher(MarkerArray, topics.OBSTACLES, qos.OBSTACLES_QOS)

    def _on_clock(self, msg: Clock) -> None:
        self.clock_ns = max(self.clock_ns, ns_from_time(msg.clock))

    def spin_until(self, predicate, timeout: float) -> bool:
        return spin_until(self.executor, predicate, timeout)

    def spin_sim(self, seconds: float, stall_s: float = 15.0) -> None:
        """Spin until the sim clock has advanced ``seconds``; fails when it stands still for
        ``stall_s`` wall seconds (a loaded machine slows the sim, it does not stop it)."""
        target = self.clock_ns + int(seconds * NS)
        while self.clock_ns < target:
            before = self.clock_ns
            advanced = self.spin_until(lambda: self.clock_ns > before and (self.clock_ns >= target or
                                                                           self.clock_ns - before > NS // 10), stall_s)
            assert advanced, f"sim clock stalled at {self.clock_ns / NS:.3f} s for {stall_s:g} s"

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    """(client, node process, log path): one sim_node (real-time factor 0) at pose A."""
    tmp = tmp_path_factory.mktemp("sim_node")
    q0 = "[" + ",".join(repr(v) for v in POSE_A) + "]"
    log = tmp / "sim_node.log"
    client = proc = None
    with isolated_domain(tmp / "ros_log") as (domain, env), open(log, "w") as out:
        try:
            proc = subprocess.Popen(
                [sys.executable, "-m", "snake_head_sim.node.sim_node", "--ros-args",
                 "-p", "real_time_factor:=0.0", "-p", f"initial_joint_positions:={q0}"],
                env=env, stdout=out, stderr=subprocess.STDOUT,
            )
            client = Client(domain)
            assert client.spin_until(lambda: client.joint_states and client.clock_ns >= 0, STARTUP_S), log.read_text()
            assert client.spin_until(lambda: client.trajectory.get_subscription_count() > 0, DISCOVERY_S)
            assert client.spin_until(lambda: client.obstacles.get_subscription_count() > 0, DISCOVERY_S)
            yield client, proc, log
        finally:
            if client is not None:
                client.close()
            if proc is not None:
                stop_process(proc)


def _positions(msg: JointState) -> np.ndarray:
    return np.array(msg.position)


def _stamp(msg) -> int:
    return ns_from_time(msg.header.stamp)


def test_outputs_are_published_on_sim_time(sim):
    client, _, _ = sim
    client.spin_sim(0.3)
    names = tuple(client.joint_states[-1].name)
    assert names == load_robot().joint_names
    last = client.joint_states[-1]
    assert len(last.velocity) == 16 and len(last.effort) == 16
    stamps = np.array([_stamp(m) for m in client.joint_states])
    assert np.all(np.diff(stamps) > 0)
    assert np.all(stamps % (10 * 1_000_000) == 0)  # 100 Hz on the 1 ms step grid
    assert client.stability and client.stability[-1].support_polygon.shape[0] >= 3
    np.testing.assert_allclose(_positions(last), POSE_A, atol=np.radians(0.2))
    # the base pose comes with every joint state, the same stamp, link_1 where the robot was put
    base = {_stamp(m): m for m in client.base_poses}
    assert sum(_stamp(m) in base for m in client.joint_states) >= len(client.joint_states) - 2
    frame = base_pose_from_msg(client.base_poses[-1])
    np.testing.assert_allclose(frame[:3, 3], load_robot().tail_frame[:3, 3], atol=2e-3)


def test_robot_markers_show_the_measured_links(sim):
    """The link boxes of /snake_head/robot_markers are where the measured joint angles put them
    (FK from the first box's frame), with the support polygon and ZMP of the stability stream."""
    client, _, _ = sim
    robot = load_robot()
    assert client.spin_until(lambda: len(client.markers) >= 3, 10.0)
    decoded = robot_markers_from_msg(client.markers[-1])
    stamp = ns_from_time(client.markers[-1].markers[-1].header.stamp)
    assert decoded.centres.shape == (robot.n_links, 3)
    np.testing.assert_allclose(decoded.sizes[:, 0], robot.link_lengths)
    np.testing.assert_allclose(decoded.sizes[:, 1:], np.broadcast_to(robot.section, (robot.n_links, 2)))
    q = _positions(min(client.joint_states, key=lambda m: abs(_stamp(m) - stamp)))  # the pose is held
    expected = link_frames(robot, q)
    # the sim's base may settle a little: compare in the frame of the first box
    base = np.eye(4)
    x, y, z, w = decoded.quaternions[0]
    base[:3, :3] = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                             [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                             [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    base[:3, 3] = decoded.centres[0] - base[:3, 0] * 0.5 * robot.link_lengths[0]
    frames = link_frames(robot, q, base_frame=base)
    np.testing.assert_allclose(decoded.centres, link_centres(robot, frames), atol=2e-4)
    assert np.abs(decoded.centres - link_centres(robot, expected)).max() < 0.01  # near the nominal tail frame
    assert decoded.support_polygon is not None and decoded.support_polygon.shape[0] >= 4
    np.testing.assert_allclose(decoded.support_polygon[0], decoded.support_polygon[-1])  # closed
    assert decoded.zmp is not None and decoded.zmp[2] == pytest.approx(robot.ground_z)


def test_bad_trajectories_are_rejected_and_the_node_holds(sim):
    client, proc, log = sim
    robot = load_robot()
    names = list(robot.joint_names)
    point = JointTrajectoryPoint(positions=[0.0] * 16)
    point.time_from_start.sec = 1
    bad = [
        JointTrajectory(joint_names=names, points=[JointTrajectoryPoint(positions=[float("nan")] * 16)]),
        JointTrajectory(joint_names=["joint_1", "joint_77"], points=[JointTrajectoryPoint(positions=[0.0, 0.0])]),
        JointTrajectory(joint_names=names, points=[point, JointTrajectoryPoint(positions=[0.0] * 16)]),  # 1 s then 0 s
        JointTrajectory(joint_names=names, points=[]),
    ]
    for msg in bad:
        client.trajectory.publish(msg)
    # every one on sim_status, named by the trajectory's header stamp (the report skips exactly those)
    assert client.spin_until(lambda: sum("rejected joint trajectory" in m.message for m in client.sim_status) >= len(bad),
                             10.0)
    # in the log the first; the others (bad_input too, within a second) are counted in the next line
    assert 1 <= log.read_text().count("rejected joint trajectory") <= len(bad), log.read_text()
    rejected = [execution_event_from_msg(m) for m in client.sim_status if "rejected joint trajectory" in m.message]
    assert all(m.level == DiagnosticStatus.WARN for m in client.sim_status if "rejected joint trajectory" in m.message)
    assert [e.event for e in rejected] == ["refused"] * len(bad)
    client.spin_sim(0.5)
    assert proc.poll() is None
    np.testing.assert_allclose(_positions(client.joint_states[-1]), POSE_A, atol=np.radians(0.2))


def test_slow_head_raise_is_tracked_and_zmp_matches_cop(sim):
    client, _, _ = sim
    robot = load_robot()
    a, b = np.array(POSE_A), np.array(POSE_B)
    times = np.linspace(0.0, RAISE_S, 9)
    s = times / RAISE_S
    pos = a + np.outer(10 * s**3 - 15 * s**4 + 6 * s**5, b - a)
    vel = np.outer((30 * s**2 - 60 * s**3 + 30 * s**4) / RAISE_S, b - a)
    acc = np.outer((60 * s - 180 * s**2 + 120 * s**3) / RAISE_S**2, b - a)
    stamp = client.clock_ns + int(LEAD_S * NS)
    client.trajectory.publish(joint_trajectory_to_msg(robot.joint_names, times, pos, vel, acc, stamp_ns=stamp))
    first_js, first_st = len(client.joint_states), len(client.stability)
    client.spin_sim(LEAD_S + RAISE_S + 1.0)
    # The reference the node must follow: hold A until the stamp (the first point is A), then
    # the quintic segments (joint_trajectory_controller sampling).
    start = JointReference(a, np.zeros(16), np.zeros(16))
    ref = TrajectoryReference(0.0, stamp / NS, start, range(16), times, pos, vel, acc)
    states = [m for m in client.joint_states[first_js:] if _stamp(m) >= stamp]
    assert len(states) > 0.5 * (RAISE_S + 1.0) * 100  # most of the 100 Hz joint states arrived
    err = np.array([_positions(m) - ref.sample(_stamp(m) / NS).positions for m in states])
    assert np.degrees(np.sqrt(np.mean(err**2, axis=0))).max() <= 1.0
    assert np.degrees(np.abs(_positions(states[-1]) - b)).max() <= 0.5
    reports = [r for r in client.stability[first_st:] if r.stamp_ns >= stamp]
    assert reports
    for r in reports:
        assert np.linalg.norm(r.zmp - r.cop) <= 0.01
        assert r.stable and r.zmp_margin > 0.0 and r.com_margin > 0.0
        assert signed_margin(r.support_polygon, r.cop) > 0.0 and r.cop_margin > 0.0
    # The support polygon's vertices are ground points of the chain, mostly base joints, which
    # do not move between A and B: a sliding base would carry all of them away.
    before, after = client.stability[first_st].support_polygon, reports[-1].support_polygon
    gaps = np.linalg.norm(before[:, None, :] - after[None, :, :], axis=-1).min(axis=1)
    assert np.count_nonzero(gaps < 0.005) >= 4


def test_a_late_trajectory_starts_now_and_is_tracked_to_its_end(sim):
    """Stamped 0.33 s before the sim's clock (a plan that arrives late): like the JTC the sim
    starts it now instead of refusing it, says so (accepted, late_s), and the robot ends on its
    last point; the answers are named by the trajectory's stamp."""
    client, _, _ = sim
    robot = load_robot()
    a, b = np.array(POSE_B), np.array(POSE_A)  # back from B (where the raise left it) to A
    times = np.linspace(0.0, RAISE_S, 81)  # points 50 ms apart, like the planner's
    s = times / RAISE_S
    pos = a + np.outer(10 * s**3 - 15 * s**4 + 6 * s**5, b - a)
    vel = np.outer((30 * s**2 - 60 * s**3 + 30 * s**4) / RAISE_S, b - a)
    acc = np.outer((60 * s - 180 * s**2 + 120 * s**3) / RAISE_S**2, b - a)
    stamp = client.clock_ns - int(0.33 * NS)
    before = len(client.sim_status)
    client.trajectory.publish(joint_trajectory_to_msg(robot.joint_names, times, pos, vel, acc, stamp_ns=stamp))
    events = lambda: [e for e in (execution_event_from_msg(m) for m in client.sim_status[before:]  # noqa: E731
                                  if is_execution_event(m)) if e.trajectory_stamp_ns == stamp]
    assert client.spin_until(lambda: any(e.event == "executed" for e in events()), 60.0), \
        [m.message for m in client.sim_status[before:]]
    accepted, executed = events()
    assert accepted.event == "accepted" and accepted.late_s >= 0.33 and "late" in accepted.message
    assert accepted.start_ns - stamp == pytest.approx(accepted.late_s * NS, abs=2e6)  # joined at its arrival
    assert accepted.end_ns == stamp + int(RAISE_S * NS)
    assert executed.stamp_ns >= accepted.end_ns
    client.spin_sim(0.5)
    assert np.degrees(np.abs(_positions(client.joint_states[-1]) - b)).max() <= 0.5


def test_obstacle_distance_is_published(sim):
    client, _, _ = sim
    robot = load_robot()
    q = _positions(client.joint_states[-1])
    head = chain_points(robot, q)[-1]
    centre = head + np.array([0.0, 0.0, 0.25])
    client.obstacles.publish(spheres_to_marker_array([Sphere(id=3, centre=centre, radius=0.05)], replace_all=True))
    assert client.spin_until(lambda: len(client.distances) >= 3, 10.0)
    expected = envelope_distances(chain_points(robot, q), centre[None], np.array([0.05]), robot.envelope_radius, 1e-4).min()
    assert client.distances[-1] == pytest.approx(expected, abs=0.005)
    client.obstacles.publish(spheres_to_marker_array([], replace_all=True))
    # At real-time factor 0 the sim runs ahead of a loaded machine's message delivery: wait
    # for a quiet half second of sim time (the delete in effect), then expect no more.
    deadline = time.monotonic() + 30.0
    while True:
        count = len(client.distances)
        client.spin_sim(0.5)
        if len(client.distances) == count:
            break
        assert time.monotonic() < deadline, "min obstacle distance still published after the delete"
    client.spin_sim(1.0)
    assert len(client.distances) == count  # nothing published without obstacles


def test_leaning_out_is_reported_unstable_before_tipping(sim):
    client, _, _ = sim
    robot = load_robot()
    lean = _positions(client.joint_states[-1])
    lean[8] -= np.radians(60.0)
    first = len(client.stability)
    client.trajectory.publish(joint_trajectory_to_msg(robot.joint_names, [LEAN_S], lean[None, :]))
    client.spin_sim(LEAN_S + 0.5)
    reports = client.stability[first:]
    unstable = next(i for i, r in enumerate(reports) if not r.stable)
    assert reports[unstable].com_margin < 0.0 or reports[unstable].zmp_margin < 0.0
    # Still standing when it is reported: the centre of pressure is inside the contacts.
    assert reports[unstable].cop_margin > 0.002
    tipped = next(i for i, r in enumerate(reports) if r.cop_margin < 0.002)  # CoP at the hull's edge
    assert reports[tipped].stamp_ns - reports[unstable].stamp_ns > 0.1 * NS  # >= 2 samples earlier


def test_node_survived_everything_and_stops_cleanly_on_sigint(sim):
    _, proc, log = sim
    assert proc.poll() is None
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=10) == 0
    text = log.read_text()
    assert "Traceback" not in text
    assert 1 <= text.count("rejected joint trajectory") <= 4  # bad_input refusals, a line a second


def test_a_tick_at_real_time_stops_stepping_at_its_wall_budget(monkeypatch):
    """At a real-time factor > 0 a tick steps for at most _TICK_BUDGET_S of wall time, publishes
    what it captured, and leaves the rest due to the next tick (the pacer counts only the steps
    done); flat out (factor 0) it runs its max_steps_per_tick. The wall clock here is a fake that
    advances 3 ms a physics step."""
    from types import SimpleNamespace

    from snake_head_sim.core.pacer import StepPacer
    from snake_head_sim.node import sim_node as sn

    wall = [0.0]

    class FakeSim:
        steps = 0
        watchdog = SimpleNamespace(drain=lambda: [])

        def step(self):
            self.steps += 1
            wall[0] += 0.003

    monkeypatch.setattr(sn, "time", SimpleNamespace(monotonic=lambda: 0.1, perf_counter=lambda: wall[0]))

    def node(factor):
        published = []
        return SimpleNamespace(
            _paused=False, _pacer=StepPacer(0.001, factor, 100, now=0.0), _sim=FakeSim(), _next_output=10**9,
            _publish_captured=lambda: published.append(1), _publish_events=lambda: None,
            _action=SimpleNamespace(tick=lambda: None), _lag_events=0, _capture_outputs=lambda: None,
            published=published,
        )

    per_tick = math.ceil(sn._TICK_BUDGET_S / 0.003)  # 0.02 / 0.003 = 6.7: far from a rounding edge
    real_time = node(1.0)
    assert real_time._pacer.due(0.1) == 100  # 100 steps due at once (0.1 s of sim time)
    sn.SimNode._tick(real_time)
    assert real_time._sim.steps == per_tick < 100 and real_time.published == [1]
    sn.SimNode._tick(real_time)  # the backlog goes on at the next tick, none lost or repeated
    assert real_time._sim.steps == 2 * per_tick and real_time._pacer.due(0.1) == 100 - 2 * per_tick
    flat_out = node(0.0)
    sn.SimNode._tick(flat_out)
    assert flat_out._sim.steps == 100
