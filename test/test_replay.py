"""snake-head replay and bag-info on bags written here: order, content, QoS and timing of the
republished bytes, delivery to a slow subscriber and the report of what a stalled one did not
acknowledge, --rate / --topics / --start-offset / --clock, Ctrl-C, and bad input."""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy  # noqa: F401 - ROS is installed wherever this suite runs: fail at collection, never skip
from mcap.writer import Writer
from mcap_ros2._dynamic import serialize_dynamic
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

from bag_check import SNAKE_HEAD
from ros_env import ClientNode, client_in_domain, isolated_domain, spin_until, stop_process
from snake_head_msgs_py import qos, topics
from snake_head_sim.bag import msgdefs
from snake_head_sim.bag.writer import BagWriter

T0 = 1_700_000_000_000_000_000  # ns, the bag's first log time
N = 2000  # joint states in the timing bag
STEP_NS = 2_000_000  # ns between recorded joint states: 4 s of bag
# Loose bounds for a loaded, shared 2-core machine (the test runs next to other suites): the
# 5 ms p95 / 2 % targets are measured by bench/replay.py, not asserted here.
P95_BOUND_S = 0.05
RATE2_REL_TOL = 0.10
SLOW_N = 6000  # joint states replayed to the slow subscriber
SLOW_S = 0.003  # s the slow subscriber takes per message
LATCHED = {"history": "keep_last", "depth": 1, "reliability": "reliable", "durability": "transient_local"}
STREAM = {"history": "keep_last", "depth": 10, "reliability": "reliable", "durability": "volatile"}


def _encoder(type_name: str):
    return serialize_dynamic(type_name, msgdefs.message_definition(type_name))[type_name]


def write_bag(path: Path, n: int = N, step_ns: int = STEP_NS, payload: int = 0, sim_clock: bool = False) -> list[float]:
    """A bag of ``n`` numbered joint states (position[0] = k, ``payload`` efforts) at irregular
    multiples of ``step_ns``, plus one latched obstacle array (and, with ``sim_clock``, a /clock
    of its own time base beside each joint state: a recorded sim's); the recorded offsets (s)."""
    js = _encoder("sensor_msgs/msg/JointState")
    markers = _encoder("visualization_msgs/msg/MarkerArray")
    rng = np.random.default_rng(12)
    offsets = np.cumsum(rng.integers(1, 3, size=n)) * step_ns // 2  # irregular: 1 or 2 half-steps
    with BagWriter(path) as writer:
        j = writer.add_topic(topics.JOINT_STATES, "sensor_msgs/msg/JointState", [STREAM])
        m = writer.add_topic(topics.OBSTACLES, "visualization_msgs/msg/MarkerArray", [LATCHED])
        writer.write(m, markers({"markers": []}), T0)
        c = writer.add_topic(topics.CLOCK, "rosgraph_msgs/msg/Clock", [STREAM]) if sim_clock else None
        for k, off in enumerate(offsets):
            if c is not None:
                writer.write(c, _encoder("rosgraph_msgs/msg/Clock")({"clock": {"sec": 7 + k % 3, "nanosec": 0}}),
                             T0 + int(off))
            writer.write(j, js({"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": "w"}, "name": ["a"],
                                "position": [float(k)], "velocity": [], "effort": [0.5 * k] * payload}),
                         T0 + int(off))
    return [off * 1e-9 for off in offsets]


class Listener(ClientNode):
    def __init__(self, domain: int) -> None:
        super().__init__(domain, "replay_test")
        # (middleware receive time in s, number): when it arrived, however late the test takes it
        self.joints: list[tuple[float, int]] = []
        self.obstacles: list[MarkerArray] = []
        self.clock: list[int] = []
        self.node.create_subscription(JointState, topics.JOINT_STATES,
                                      lambda m, info: self.joints.append((info["received_timestamp"] * 1e-9,
                                                                          int(m.position[0]))),
                                      qos.reliable_qos(10_000))  # a slow test must not drop any
        self.node.create_subscription(MarkerArray, topics.OBSTACLES, self.obstacles.append, qos.OBSTACLES_QOS)
        self.node.create_subscription(Clock, topics.CLOCK,
                                      lambda m: self.clock.append(m.clock.sec * 10**9 + m.clock.nanosec),
                                      qos.CLOCK_QOS)


@pytest.fixture
def ros(tmp_path):
    with client_in_domain(tmp_path, Listener) as pair:
        yield pair


QUIET_S = 2.0  # s without a new message after which a subscriber has taken everything it got


def spin_until_quiet(client: ClientNode, count, timeout: float = 300.0) -> None:
    """Spin until ``count()`` has not grown for :data:`QUIET_S` (the subscription's queue is
    drained: what is not there by then was not delivered)."""
    last = [count(), time.monotonic()]

    def quiet() -> bool:
        if count() != last[0]:
            last[:] = [count(), time.monotonic()]
        return time.monotonic() - last[1] >= QUIET_S

    spin_until(client.executor, quiet, timeout)


def replay(env: dict, listener: Listener, *args: str, until=None, timeout: float = 60.0) -> tuple[int, str]:
    """Run ``snake-head replay`` (it waits for the listener's subscriptions by default) while the
    listener spins; (exit status, stderr), or (the process, "") once ``until()`` holds."""
    proc = subprocess.Popen([SNAKE_HEAD, "replay", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    spin_until(listener.executor, lambda: proc.poll() is not None or (until is not None and until()), timeout)
    if until is not None and proc.poll() is None:
        return proc, ""
    spin_until_quiet(listener, lambda: len(listener.joints))
    _, err = proc.communicate(timeout=30)
    return proc.returncode, err


@pytest.mark.ros
def test_replay_republishes_everything_in_order_at_the_recorded_timing(ros, tmp_path):
    listener, env = ros
    bag = tmp_path / "bag"
    recorded = write_bag(bag)
    code, err = replay(env, listener, str(bag))
    assert code == 0, err
    assert [k for _, k in listener.joints] == list(range(N))
    assert len(listener.obstacles) == 1  # through a transient-local subscription: recorded QoS kept
    times = np.array([t for t, _ in listener.joints])
    actual = times - times[0]
    expected = np.array(recorded) - recorded[0]
    p95 = float(np.percentile(np.abs(actual - expected), 95))
    assert p95 <= P95_BOUND_S, p95


@pytest.mark.ros
def test_rate_two_halves_the_duration(ros, tmp_path):
    listener, env = ros
    bag = tmp_path / "bag"
    recorded = write_bag(bag, n=400, step_ns=10_000_000)  # 4 s of bag
    code, err = replay(env, listener, str(bag), "--rate", "2")
    assert code == 0, err
    assert len(listener.joints) == 400
    duration = listener.joints[-1][0] - listener.joints[0][0]
    assert duration == pytest.approx((recorded[-1] - recorded[0]) / 2, rel=RATE2_REL_TOL)


@pytest.mark.ros
def test_topics_start_offset_and_clock(ros, tmp_path):
    listener, env = ros
    bag = tmp_path / "bag"
    recorded = write_bag(bag, n=300, step_ns=10_000_000)
    code, err = replay(env, listener, str(bag), "--topics", topics.JOINT_STATES, "--start-offset", "1.0",
                       "--clock", "50", "--rate", "2")
    assert code == 0, err
    assert not listener.obstacles  # not among --topics
    first = next(k for k, off in enumerate(recorded) if off >= 1.0)
    assert [k for _, k in listener.joints] == list(range(first, 300))
    assert len(listener.clock) > 10
    clock = np.array(listener.clock)
    assert np.all(np.diff(clock) > 0)
    assert T0 + 1e9 - 1e8 <= clock[0] and clock[-1] <= T0 + recorded[-1] * 1e9 + 1e8


@pytest.mark.ros
def test_replay_clock_on_a_bag_with_its_own_clock_publishes_one_clock(ros, tmp_path):
    """--clock on a bag that recorded a sim's /clock: only the generated one, monotonic in bag
    time (replaying both gave a clock that jumped back many times a second)."""
    listener, env = ros
    bag = tmp_path / "bag"
    recorded = write_bag(bag, n=200, step_ns=10_000_000, sim_clock=True)
    code, err = replay(env, listener, str(bag), "--clock", "50")
    assert code == 0, err
    assert "the bag's own /clock is not replayed" in err
    clock = np.array(listener.clock)
    assert len(clock) > 10 and np.all(np.diff(clock) > 0)
    assert T0 - 1e8 <= clock[0] and clock[-1] <= T0 + recorded[-1] * 1e9 + 1e8  # none of the bag's 7-9 s


class SlowListener(ClientNode):
    """A reliable keep-all subscriber that takes :data:`SLOW_S` over each joint state."""

    def __init__(self, domain: int) -> None:
        super().__init__(domain, "slow_replay_test")
        self.numbers: list[int] = []
        self.node.create_subscription(JointState, topics.JOINT_STATES, self._take,
                                      QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1,
                                                 reliability=ReliabilityPolicy.RELIABLE))

    def _take(self, msg: JointState) -> None:
        self.numbers.append(int(msg.position[0]))
        time.sleep(SLOW_S)


@pytest.mark.ros
def test_a_slow_subscriber_gets_every_message_in_order(tmp_path):
    """A 6 s bag at --rate 100 (a burst) to a subscriber that takes 3 ms a message: a writer that
    keeps the last 1,000 without waiting for acknowledgements delivered 4,644 and 5,360 of 6,000."""
    with client_in_domain(tmp_path, SlowListener) as (listener, env):
        bag = tmp_path / "bag"
        write_bag(bag, n=SLOW_N, step_ns=1_000_000)
        proc = subprocess.Popen([SNAKE_HEAD, "replay", str(bag), "--topics", topics.JOINT_STATES, "--rate", "100"],
                                env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            spin_until(listener.executor, lambda: proc.poll() is not None, 600.0)
            spin_until_quiet(listener, lambda: len(listener.numbers))
        finally:
            stop_process(proc)
        _, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert listener.numbers == list(range(SLOW_N))


STALLED_SUBSCRIBER = """
import sys
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

rclpy.init()
node = rclpy.create_node("stalled_subscriber")
first = []
def take(msg):
    if not first:
        first.append(msg)
        print("first", flush=True)
node.create_subscription(JointState, sys.argv[1], take, QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE))
rclpy.spin(node)
"""


@pytest.mark.ros
def test_what_a_stalled_subscriber_did_not_acknowledge_is_reported_in_one_line(tmp_path):
    bag = tmp_path / "bag"
    write_bag(bag, n=2000, step_ns=4_000_000)  # 6 s of bag, time to stop the subscriber after its first
    with isolated_domain(tmp_path / "ros_log") as (_, env):
        sub = subprocess.Popen([sys.executable, "-c", STALLED_SUBSCRIBER, topics.JOINT_STATES], env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        proc = subprocess.Popen([SNAKE_HEAD, "replay", str(bag), "--topics", topics.JOINT_STATES, "--ack-timeout", "1"],
                                env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            assert select.select([sub.stdout], [], [], 60.0)[0] and sub.stdout.readline().strip() == "first"
            os.kill(sub.pid, signal.SIGSTOP)  # alive and matched, acknowledging nothing more
            _, err = proc.communicate(timeout=120)
        finally:
            os.kill(sub.pid, signal.SIGCONT)
            stop_process(proc)
            stop_process(sub)
    last = err.strip().splitlines()[-1]
    assert proc.returncode == 1 and "Traceback" not in err, err
    assert last.startswith("snake-head replay: 2000 messages published") and "not acknowledged" in last, last
    unacknowledged = int(last.split("up to ")[1].split()[0])
    assert 0 < unacknowledged <= 2000 and last.endswith(f"({topics.JOINT_STATES} {unacknowledged})"), last


@pytest.mark.ros
def test_ctrl_c_stops_at_once(ros, tmp_path):
    listener, env = ros
    bag = tmp_path / "bag"
    write_bag(bag, n=200, step_ns=200_000_000)  # 20 s of bag
    proc, _ = replay(env, listener, str(bag), until=lambda: len(listener.joints) >= 3)
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=10)
    assert time.monotonic() - sent < 2.0
    assert proc.returncode == 0 and "stopped after" in err and "Traceback" not in err


def _fails_in_one_line(*args: str) -> str:
    out = subprocess.run([SNAKE_HEAD, *args], capture_output=True, text=True, timeout=60)
    assert out.returncode != 0 and out.stderr.count("\n") == 1 and "Traceback" not in out.stderr, out.stderr
    return out.stderr


def test_bad_bags_fail_in_one_line(tmp_path):
    assert "no such file" in _fails_in_one_line("replay", str(tmp_path / "missing"))
    empty = tmp_path / "empty"
    empty.mkdir()
    assert "no bag here" in _fails_in_one_line("replay", str(empty))
    corrupt = tmp_path / "corrupt"
    corrupt.mkdir()
    (corrupt / "corrupt_0.mcap").write_bytes(np.random.default_rng(3).bytes(5000))
    for command in ("replay", "bag-info"):
        assert "not an MCAP file" in _fails_in_one_line(command, str(corrupt))
    unknown = tmp_path / "unknown.mcap"
    with open(unknown, "wb") as stream:
        writer = Writer(stream)
        writer.start(profile="ros2")
        schema = writer.register_schema("foo_msgs/msg/Bar", "ros2msg", b"int32 x\n")
        channel = writer.register_channel("/foo", "cdr", schema)
        writer.add_message(channel, log_time=T0, data=b"\x00\x01\x00\x00\x05\x00\x00\x00", publish_time=T0)
        writer.finish()
    assert "unknown message type foo_msgs/msg/Bar" in _fails_in_one_line("replay", str(unknown))


@pytest.mark.ros
def test_truncated_bag_replays_what_is_readable_and_says_what_was_lost(ros, tmp_path):
    listener, env = ros
    bag = tmp_path / "bag"
    write_bag(bag, n=3000, step_ns=1_000_000, payload=300)  # 2.4 KB a message: 7 MB, several chunks
    (path,) = bag.glob("*.mcap")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) * 2 // 3])  # cut inside a chunk or its indexes
    info = subprocess.run([SNAKE_HEAD, "bag-info", str(bag)], capture_output=True, text=True, timeout=60)
    assert info.returncode == 0 and "incomplete" in info.stdout, info.stderr
    readable = int(info.stdout.split("Messages:")[1].split()[0])
    assert 0 < readable < 3001
    code, err = replay(env, listener, str(bag), "--rate", "3")
    assert code == 0, err
    assert "incomplete" in err and "bytes unreadable" in err
    assert "metadata.yaml lists 3001 messages" in err
    numbers = [k for _, k in listener.joints]
    assert numbers == list(range(len(numbers))) and len(numbers) + 1 == readable  # plus the obstacle array
