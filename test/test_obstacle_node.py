"""obstacle_node as a real process on an isolated ROS domain: moving spheres on the wire, reload
by parameter, bad files refused while the last good set stays published; with the sim node its
min_obstacle_distance follows a moving sphere."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import rclpy  # noqa: F401 - ROS is installed wherever this suite runs: fail at collection, never skip
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from visualization_msgs.msg import Marker, MarkerArray

from ros_env import ClientNode, client_in_domain, stop_process
from snake_head_msgs_py import qos, topics
from snake_head_msgs_py.obstacles import apply_obstacle_markers, spheres_from_marker_array
from snake_head_msgs_py.stamps import ns_from_time
from snake_head_planner.model.kinematics import chain_points
from snake_head_planner.model.robot import load_robot
from snake_head_planner.model.tolerances import TOLERANCE_LENGTH

pytestmark = pytest.mark.ros  # every test here starts ROS nodes or rclpy

DISCOVERY_S = 30.0  # s: discovery can take ~3 s, and the node imports scipy first (slower on a busy machine)
RATE = 20.0  # Hz, the obstacle node's rate in these tests
V = np.array([0.0, 0.0, 0.05])  # m/s, the moving sphere's velocity (straight up)
LAG_S = 0.5  # s sim, oldest obstacle message the sim may still be using when a distance is sent
STILL = "- {id: 1, centre: [0.0, 0.6, 0.5], radius: 0.05}\n- {id: 2, centre: [0.3, 0.6, 0.5], radius: 0.04}\n"
MOVING = ("- {id: 1, centre: [0.0, 0.6, 0.5], radius: 0.05}\n"
          "- {id: 3, centre: [0.2, 0.5, 0.3], radius: 0.03, velocity: [0.0, 0.0, 0.05]}\n"
          "- {id: 4, centre: [0.4, 0.6, 0.5], radius: 0.03, waypoints: [[0.4, 1.0, 0.5]], period: 2.0}\n")


def start_obstacle_node(env: dict, log, *params: str) -> subprocess.Popen:
    args = [a for p in params for a in ("-p", p)]
    return subprocess.Popen([sys.executable, "-m", "snake_head_sim.node.obstacle_node", "--ros-args", *args],
                            env=env, stdout=log, stderr=subprocess.STDOUT)


class Client(ClientNode):
    def __init__(self, domain: int) -> None:
        super().__init__(domain, "obstacle_test")
        self.arrays: list[MarkerArray] = []
        self.sub = self.subscribe(self.arrays)
        self.params = self.node.create_client(SetParameters, "/obstacle_node/set_parameters")

    def subscribe(self, into: list):
        # transient local like the nodes, but deep: the test looks at every message, not just the newest
        return self.node.create_subscription(MarkerArray, topics.OBSTACLES, into.append, qos.latched_qos(1000))

    def set_file(self, path) -> tuple[bool, str]:
        """Set obstacles_file through the parameter service: (successful, reason)."""
        assert self.spin_until(self.params.service_is_ready, DISCOVERY_S)
        value = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=str(path))
        future = self.params.call_async(SetParameters.Request(parameters=[ParameterMsg(name="obstacles_file",
                                                                                       value=value)]))
        assert self.spin_until(future.done, 10.0)
        result = future.result().results[0]
        return result.successful, result.reason


@pytest.fixture
def ros(tmp_path):
    with client_in_domain(tmp_path, Client) as pair:
        yield pair


def _centres(msg: MarkerArray) -> dict[int, np.ndarray]:
    return {s.id: np.array(s.centre) for s in spheres_from_marker_array(msg)}


def test_moving_spheres_stream_and_a_reload_deletes_removed_ids(ros, tmp_path):
    client, env = ros
    still, moving = tmp_path / "still.yaml", tmp_path / "moving.yaml"
    still.write_text(STILL)
    moving.write_text(MOVING)
    with open(tmp_path / "node.log", "w") as log:
        proc = start_obstacle_node(env, log, f"obstacles_file:={still}", f"rate:={RATE}")
        try:
            assert client.spin_until(lambda: client.arrays, DISCOVERY_S), "no obstacles published"
            first = client.arrays[0]
            assert first.markers[0].action == Marker.DELETEALL  # a fresh node clears what an old one left
            assert sorted(_centres(first)) == [1, 2]
            np.testing.assert_allclose(_centres(first)[2], [0.3, 0.6, 0.5])
            client.spin_until(lambda: False, 1.0)
            assert len(client.arrays) == 1  # nothing moves: published once, latched

            assert client.set_file(moving) == (True, "")
            assert client.spin_until(lambda: len(client.arrays) >= 1 + 2 * int(RATE), 15.0)  # two seconds of motion
            k = next(i for i, a in enumerate(client.arrays) if 3 in _centres(a))
            assert all(sorted(_centres(a)) == [1, 2] for a in client.arrays[:k])  # before: the still set only
            reload = client.arrays[k]
            actions = [(m.action, m.id) for m in reload.markers[:2]]
            assert actions == [(Marker.DELETE, 2), (Marker.DELETEALL, 0)]  # id 2 is gone, then the whole set
            stale = {9: None, 1: None, 2: None}  # whatever a reader held, it ends with exactly the new set
            assert sorted(apply_obstacle_markers(stale, reload)) == [1, 3, 4]
            assert sorted(_centres(reload)) == [1, 3, 4]
            stream = client.arrays[k:]
            stamps_ns = np.array([ns_from_time(a.markers[-1].header.stamp) for a in stream], dtype=np.int64)
            stamps = (stamps_ns - stamps_ns[0]) * 1e-9  # s since the first (epoch seconds lose digits)
            c3 = np.array([_centres(a)[3] for a in stream])
            # straight up at V, by the node's own stamps (independent of when the test received them)
            np.testing.assert_allclose(c3 - c3[0], np.outer(stamps - stamps[0], V), atol=1e-9)
            assert np.median(np.diff(stamps)) == pytest.approx(1.0 / RATE, rel=0.2)
            c4 = np.array([_centres(a)[4] for a in stream])
            # the loop from (0.4, 0.6, 0.5) to (0.4, 1.0, 0.5) and back: x and z fixed, y in range
            assert np.allclose(c4[:, [0, 2]], [0.4, 0.5]) and np.all((c4[:, 1] >= 0.6 - 1e-12) & (c4[:, 1] <= 1.0))
            assert np.ptp(c4[:, 1]) > 0.3  # it really runs round (2 s of a 2 s lap)
            np.testing.assert_allclose([_centres(a)[1] for a in stream], [[0.0, 0.6, 0.5]] * len(stream))
        finally:
            stop_process(proc)
    assert proc.returncode == 0


BAD_FILES = {
    "bad_yaml": ("- {id: 1, centre: [0, 0.6, 0.5]\n", "not valid YAML"),
    "nan": ("- {id: 1, centre: [0, 0.6, .nan], radius: 0.05}\n", "spheres[0]"),
    "radius": ("- {id: 1, centre: [0, 0.6, 0.5], radius: 0.05}\n- {id: 2, centre: [0, 0.7, 0.5], radius: 0}\n",
               "spheres[1]"),
    "duplicate": ("- {id: 1, centre: [0, 0.6, 0.5], radius: 0.05}\n- {id: 1, centre: [0, 0.9, 0.5], radius: 0.05}\n",
                  "repeated"),
    "in_base": ("- {id: 5, centre: [0.0, 0.0, 0.0], radius: 0.03}\n", "sphere 5 overlaps the base part"),
}


def test_bad_files_are_refused_and_the_last_good_set_stays(ros, tmp_path):
    client, env = ros
    good = tmp_path / "good.yaml"
    good.write_text(STILL)
    with open(tmp_path / "node.log", "w") as log:
        proc = start_obstacle_node(env, log, f"obstacles_file:={good}")
        try:
            assert client.spin_until(lambda: client.arrays, DISCOVERY_S)
            for name, (text, words) in BAD_FILES.items():
                path = tmp_path / f"{name}.yaml"
                path.write_text(text)
                ok, reason = client.set_file(path)
                assert not ok and str(path) in reason and words in reason and "\n" not in reason, (name, reason)
            ok, reason = client.set_file(tmp_path / "missing.yaml")
            assert not ok and "cannot read obstacle file" in reason and "missing.yaml" in reason
            assert proc.poll() is None  # still up
            late: list[MarkerArray] = []
            client.subscribe(late)  # a late subscriber gets the last good set (transient local)
            assert client.spin_until(lambda: late, DISCOVERY_S)
            assert sorted(_centres(late[-1])) == [1, 2]
            assert len(client.arrays) == 1  # nothing was published for the refused files
        finally:
            stop_process(proc)
    text = (tmp_path / "node.log").read_text()
    assert text.count("keeping the last good set of 2 sphere(s)") == len(BAD_FILES) + 1
    assert "Traceback" not in text


def _envelope_clearance(robot, points: np.ndarray, centre: np.ndarray, radius: float, tolerance: float) -> float:
    """min over links of |closest point on the link axis - centre| - r - R - l_t (Algorithm 1),
    computed here point by point."""
    best = np.inf
    for a, b in zip(points[:-1], points[1:]):
        t = np.clip(np.dot(centre - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
        best = min(best, float(np.linalg.norm(a + t * (b - a) - centre)))
    return best - radius - robot.envelope_radius - tolerance


def test_sim_min_obstacle_distance_follows_a_moving_sphere(ros, tmp_path):
    client, env = ros
    robot = load_robot()
    tolerance = TOLERANCE_LENGTH  # l_t of Algorithm 1, the sim's too (0.1 mm: far below the bounds below)
    # a sphere rising at V above the middle of the upper part lying on the ground
    path = tmp_path / "rising.yaml"
    path.write_text("- {id: 3, centre: [-0.55, -0.15, 0.08], radius: 0.03, velocity: [0.0, 0.0, 0.05]}\n")
    # each message with the wall time the sim sent it (its DDS source timestamp): a distance's
    # sim time is read off the sim's own /clock at that wall time, however late this busy test
    # process takes the messages in
    distances: list[tuple[int, float]] = []  # (source wall ns, m)
    clock: list[tuple[int, int]] = []  # (source wall ns, sim ns)
    joints: list[JointState] = []
    n = client.node
    n.create_subscription(Float64, topics.MIN_OBSTACLE_DISTANCE,
                          lambda m, info: distances.append((int(info["source_timestamp"]), m.data)),
                          qos.MIN_OBSTACLE_DISTANCE_QOS)
    n.create_subscription(JointState, topics.JOINT_STATES, joints.append, qos.JOINT_STATES_QOS)
    n.create_subscription(Clock, topics.CLOCK,
                          lambda m, info: clock.append((int(info["source_timestamp"]), ns_from_time(m.clock))),
                          QoSProfile(depth=10000, reliability=ReliabilityPolicy.BEST_EFFORT))
    with open(tmp_path / "sim.log", "w") as sim_log, open(tmp_path / "obstacle.log", "w") as ob_log:
        sim = subprocess.Popen([sys.executable, "-m", "snake_head_sim.node.sim_node"], env=env, stdout=sim_log,
                               stderr=subprocess.STDOUT)
        obstacles = None
        try:
            assert client.spin_until(lambda: joints and clock and clock[-1][1] > 0, 30.0), "sim did not start"
            obstacles = start_obstacle_node(env, ob_log, f"obstacles_file:={path}", f"rate:={RATE}",
                                            "use_sim_time:=true")
            assert client.spin_until(lambda: len(client.arrays) > 5 and len(distances) > 50, 60.0)
            client.spin_until(lambda: False, 2.0)
        finally:
            if obstacles is not None:
                stop_process(obstacles)
            stop_process(sim)
    # the sphere's centre over sim time, from the obstacle node's stamped messages (use_sim_time)
    stamps = np.array([ns_from_time(a.markers[-1].header.stamp) for a in client.arrays], dtype=float)
    heights = np.array([_centres(a)[3][2] for a in client.arrays])
    assert np.all(np.diff(heights) > 0.0)
    q = np.array(joints[-1].position)
    points = chain_points(robot, q)
    wall, sim_ns = np.array(clock, dtype=float).T
    samples = [(float(np.interp(w, wall, sim_ns)), d) for w, d in distances]
    # from LAG_S after the first array this test took: the sim may hold an older one (the
    # obstacles are latched with depth 1, so a subscriber that matched late gets only the newest)
    samples = [(t, d) for t, d in samples if stamps[0] + LAG_S * 1e9 <= t <= stamps[-1]]
    assert len(samples) > 20
    errors, used = [], []
    for t, d in samples:
        # the sim uses an obstacle message it has taken, LAG_S old at most (looked for on both
        # sides: the obstacle node stamps with the /clock it last took, which may lag too)
        recent = [j for j in range(len(stamps)) if abs(stamps[j] - t) <= LAG_S * 1e9]
        misfit = [abs(d - _envelope_clearance(robot, points, np.array([-0.55, -0.15, heights[j]]), 0.03, tolerance))
                  for j in recent]
        best = int(np.argmin(misfit)) if misfit else None
        errors.append(np.inf if best is None else misfit[best])
        used.append(-1 if best is None else recent[best])
    errors = np.array(errors)
    # the sim's pybullet links rest within a millimetre or two of the kinematic chain
    assert np.median(errors) < 2e-3 and errors.max() < 4e-3, errors.max()
    assert np.all(np.diff(used) >= 0) and used[-1] - used[0] > 10  # it follows the sphere, in order
    assert samples[-1][1] - samples[0][1] > 0.05  # up by more than 5 cm
