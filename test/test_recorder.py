"""The recorder as a real process on an isolated ROS domain, read back with two independent
libraries (rosbags, mcap + mcap_ros2); zero loss under SIGINT and SIGTERM, all but the last chunk
under SIGKILL; bad output directories refused before subscribing."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import pytest
import rclpy  # noqa: F401 - ROS is installed wherever this suite runs: fail at collection, never skip
import yaml
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from mcap.reader import make_reader
from mcap_ros2._dynamic import serialize_dynamic
from mcap_ros2.decoder import DecoderFactory
from rclpy.duration import Duration
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import MarkerArray

from bag_check import SNAKE_HEAD, end, first_difference, plain, start_recorder, stream_numbers, wait_matched
from ros_env import ClientNode, client_in_domain, spin_until
from snake_head_msgs_py import Sphere, qos, spheres_to_marker_array, topics
from snake_head_sim.bag import msgdefs
from snake_head_sim.bag.reader import open_bag

N = 5000  # numbered messages of the loss tests (the target: at least 5,000)
ACK_S = 60.0  # s, longest wait for the recorder to acknowledge every message
CHUNK = 1024 * 1024  # bytes, the writer's chunk size
SPLIT = 200_000  # bytes, --max-bag-size of the SIGTERM test (the files compress ~20x)
TYPES = ["sensor_msgs/msg/JointState", "trajectory_msgs/msg/JointTrajectory", "visualization_msgs/msg/MarkerArray",
         "std_msgs/msg/Float64MultiArray", "diagnostic_msgs/msg/DiagnosticStatus", "rosgraph_msgs/msg/Clock"]


def _sample_messages() -> dict[str, tuple[type, QoSProfile, list]]:
    """Two messages per type, float32 fields exact in float32 (the wire rounds them)."""
    names = [f"joint_{i + 1}" for i in range(16)]
    js = [JointState(name=names, position=[0.1 * i + k for i in range(16)], velocity=[0.5] * 16, effort=[])
          for k in range(2)]
    js[1].header.stamp.sec, js[1].header.frame_id = 7, "world"
    traj = [JointTrajectory(joint_names=names[:2], points=[
        JointTrajectoryPoint(positions=[1.0, 2.0 + k], velocities=[0.0, 0.25],
                             time_from_start=Duration(seconds=1.5).to_msg())])
        for k in range(2)]
    spheres = [Sphere(1, (0.1, 0.2, 0.3), 0.05), Sphere(4, (-0.3, 0.1, 0.2), 0.04)]
    markers = [spheres_to_marker_array(spheres, 5, replace_all=True), spheres_to_marker_array(spheres[:1], 6)]
    arrays = [Float64MultiArray(data=[1.0, -2.5, 3.0e-9 + k]) for k in range(2)]
    arrays[0].layout.dim = [MultiArrayDimension(label="zmp", size=3, stride=3)]
    status = [DiagnosticStatus(level=DiagnosticStatus.WARN, name="plan", message=f"goal {k}", hardware_id=str(k),
                               values=[KeyValue(key="d_min", value="0.01")]) for k in range(2)]
    clocks = [Clock() for _ in range(2)]
    clocks[1].clock.sec, clocks[1].clock.nanosec = 12, 345
    return {
        topics.JOINT_STATES: (JointState, qos.JOINT_STATES_QOS, js),
        topics.JOINT_TRAJECTORY: (JointTrajectory, qos.JOINT_TRAJECTORY_QOS, traj),
        topics.OBSTACLES: (MarkerArray, qos.OBSTACLES_QOS, markers),
        topics.STABILITY: (Float64MultiArray, qos.STABILITY_QOS, arrays),
        topics.PLAN_STATUS: (DiagnosticStatus, qos.PLAN_STATUS_QOS, status),
        topics.CLOCK: (Clock, QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE), clocks),
    }


class Client(ClientNode):
    def __init__(self, domain: int) -> None:
        super().__init__(domain, "recorder_test")


@pytest.fixture
def ros(tmp_path):
    with client_in_domain(tmp_path, Client) as pair:
        yield pair


def test_schema_hashes_match_the_installed_type_hashes():
    """rosbags' own RIHS01 of the rebuilt ros2msg text equals the hash the package ships."""
    for name in TYPES + ["geometry_msgs/msg/PoseStamped", "nav_msgs/msg/Path", "geometry_msgs/msg/PolygonStamped"]:
        store = get_typestore(Stores.EMPTY)
        store.register(get_types_from_msg(msgdefs.message_definition(name), name))
        assert store.hash_rihs01(name) == msgdefs.type_hash(name), name


@pytest.mark.ros
def test_every_type_reads_back_equal_with_rosbags_and_mcap(ros, tmp_path):
    client, env = ros
    samples = _sample_messages()
    bag = tmp_path / "bag"
    proc = start_recorder(bag, env, "--topics", *samples)
    try:
        pubs = {t: client.node.create_publisher(cls, t, profile) for t, (cls, profile, _) in samples.items()}
        assert wait_matched(client.executor, pubs.values()), "recorder did not subscribe"
        for topic, (_, _, msgs) in samples.items():
            for msg in msgs:
                pubs[topic].publish(msg)
        for pub in pubs.values():
            assert pub.wait_for_all_acked(Duration(seconds=ACK_S))
    finally:
        code, err = end(proc)
    assert code == 0, err
    expected = {t: [plain(m) for m in msgs] for t, (_, _, msgs) in samples.items()}

    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap" and meta["ros_distro"] == "jazzy"
    assert meta["message_count"] == 12
    by_topic = {e["topic_metadata"]["name"]: e for e in meta["topics_with_message_count"]}
    assert set(by_topic) == set(samples)
    for topic, entry in by_topic.items():
        assert entry["message_count"] == 2
        tm = entry["topic_metadata"]
        assert tm["type_description_hash"] == msgdefs.type_hash(tm["type"])
        offered = tm["offered_qos_profiles"]
        assert isinstance(offered, list) and offered[0]["reliability"] == "reliable"
    assert by_topic[topics.OBSTACLES]["topic_metadata"]["offered_qos_profiles"][0]["durability"] == "transient_local"
    assert by_topic[topics.JOINT_STATES]["topic_metadata"]["offered_qos_profiles"][0]["durability"] == "volatile"

    store = get_typestore(Stores.ROS2_JAZZY)  # rosbags' own definitions, not ours
    got: dict[str, list] = {}
    with Reader(bag) as reader:
        for connection, _, raw in reader.messages():
            got.setdefault(connection.topic, []).append(plain(store.deserialize_cdr(raw, connection.msgtype)))
    assert got == expected, first_difference(got, expected)

    files = sorted(bag.glob("*.mcap"))
    assert len(files) == 1
    with open(files[0], "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        assert {c.compression for c in summary.chunk_indexes} <= {"zstd", "lz4"}
        assert summary.statistics.message_count == 12
        got = {}
        for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            got.setdefault(channel.topic, []).append(plain(decoded))
            assert message.log_time >= message.publish_time > 0
    assert got == expected, first_difference(got, expected)


def _numbered(client: Client, env: dict, bag: Path, sig: int, *args: str, ready=None) -> tuple[int, str]:
    """Publish N numbered joint states while a recorder runs, wait until all are acknowledged
    (and ``ready()``, when given, holds), then send ``sig`` to the recorder; (exit status, stderr)."""
    profile = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=N, reliability=ReliabilityPolicy.RELIABLE)
    pub = client.node.create_publisher(JointState, topics.JOINT_STATES, profile)
    proc = start_recorder(bag, env, "--topics", topics.JOINT_STATES, *args)
    try:
        assert wait_matched(client.executor, [pub]), "recorder did not subscribe"
        names = [f"joint_{i + 1}" for i in range(16)]
        for k in range(N):
            pub.publish(JointState(name=names, position=[float(k)] * 16, velocity=[0.0] * 16, effort=[0.0] * 16))
        assert pub.wait_for_all_acked(Duration(seconds=ACK_S))
        if ready is not None:
            assert spin_until(client.executor, ready, ACK_S), "the recorder did not get its messages on disk"
    except BaseException:
        proc.kill()
        proc.communicate()
        raise
    return end(proc, sig)


def _joint_state_size() -> int:
    """Bytes of one numbered 16-joint joint state in CDR (mcap_ros2's encoder, not rclpy's)."""
    name = "sensor_msgs/msg/JointState"
    encode = serialize_dynamic(name, msgdefs.message_definition(name))[name]
    return len(encode({"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
                       "name": [f"joint_{i + 1}" for i in range(16)], "position": [1.0] * 16,
                       "velocity": [0.0] * 16, "effort": [0.0] * 16}))


def _listed(bag: Path) -> int:
    """Messages metadata.yaml says are on disk (0 before it exists)."""
    try:
        return int(yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["message_count"])
    except (OSError, TypeError, KeyError):
        return 0


def _numbers_rosbags(bag: Path) -> list[int]:
    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(bag) as reader:
        return [int(store.deserialize_cdr(raw, c.msgtype).position[0]) for c, _, raw in reader.messages()]


@pytest.mark.ros
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_no_message_lost_when_stopped(ros, tmp_path, sig):
    client, env = ros
    bag = tmp_path / "bag"
    # SIGTERM also splits: three files or more, one metadata.yaml
    extra = ("--max-bag-size", str(SPLIT)) if sig == signal.SIGTERM else ()
    code, err = _numbered(client, env, bag, sig, *extra)
    assert code == 0, err
    assert _numbers_rosbags(bag) == list(range(N))
    files = sorted(bag.glob("*.mcap"))
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["relative_file_paths"] == [f["path"] for f in meta["files"]]
    assert sorted(meta["relative_file_paths"]) == sorted(f.name for f in files)
    assert sum(f["message_count"] for f in meta["files"]) == meta["message_count"] == N
    if sig == signal.SIGTERM:
        assert len(files) >= 3
        assert all(f.stat().st_size < 2 * SPLIT for f in files)  # split before the limit plus one message
    else:
        assert len(files) == 1


@pytest.mark.ros
def test_sigkill_loses_at_most_the_last_chunk(ros, tmp_path):
    client, env = ros
    bag = tmp_path / "bag"
    # Acknowledged is not yet taken: a loaded recorder may still hold messages in its queue, and a
    # SIGKILL loses those as well. So kill it once metadata.yaml (kept current, one rewrite per
    # finished chunk) says all but at most one chunk's worth are on disk.
    per_chunk = CHUNK // _joint_state_size() + 1  # messages one chunk holds at most
    on_disk = lambda: _listed(bag) >= N - per_chunk  # noqa: E731
    code, _ = _numbered(client, env, bag, signal.SIGKILL, ready=on_disk)
    assert code == -signal.SIGKILL
    (path,) = bag.glob("*.mcap")
    numbers, sizes = stream_numbers(path)  # mcap's own stream reader, stopping at the cut
    assert min(sizes) == _joint_state_size()
    assert numbers == list(range(len(numbers)))  # a gap-free prefix
    assert N - len(numbers) <= per_chunk  # at most one chunk lost
    info = open_bag(bag)
    assert info.metadata.message_count == len(numbers)
    assert not info.files[0].complete
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["message_count"] == len(numbers)  # kept current: lists exactly what is on disk
    out = subprocess.run([SNAKE_HEAD, "bag-info", str(bag)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert f"Messages:          {len(numbers)}" in out.stdout and "incomplete" in out.stdout
    # reindex (like ros2 bag reindex): then the other readers open it and read every message
    out = subprocess.run([SNAKE_HEAD, "reindex", str(bag)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert f"{len(numbers)} messages" in out.stderr and (tmp_path / "bag.unindexed").is_dir()
    with Reader(bag) as reader:  # rosbags refused the killed bag ("File end magic is invalid")
        store = get_typestore(Stores.ROS2_JAZZY)
        again = [int(store.deserialize_cdr(raw, conn.msgtype).position[0])
                 for conn, _, raw in reader.messages() if conn.topic == topics.JOINT_STATES]
    assert again == numbers
    (path,) = bag.glob("*.mcap")
    with open(path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None and sum(summary.statistics.channel_message_counts.values()) == len(numbers)
    out = subprocess.run([SNAKE_HEAD, "reindex", str(bag)], capture_output=True, text=True, timeout=60)
    assert out.returncode != 0 and "exists" in out.stderr and len(out.stderr.strip().splitlines()) == 1


def test_non_empty_or_unwritable_output_refused_before_subscribing(tmp_path):
    full = tmp_path / "full"
    full.mkdir()
    (full / "x").write_text("x")
    blocker = tmp_path / "file"
    blocker.write_text("")
    for output, words in ((full, "not empty"), (blocker / "bag", "cannot write")):
        out = subprocess.run([SNAKE_HEAD, "record", "--all", "--output", str(output)], capture_output=True,
                             text=True, timeout=60)
        assert out.returncode == 1
        assert out.stderr.count("\n") == 1 and words in out.stderr, out.stderr
    assert sorted(p.name for p in full.iterdir()) == ["x"]


def _recorder_node(env: dict, *params: str) -> subprocess.Popen:
    args = [a for p in params for a in ("-p", p)]
    return subprocess.Popen([sys.executable, "-m", "snake_head_sim.node.recorder_node", "--ros-args", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.mark.ros
def test_recorder_node_takes_its_parameters_and_refuses_a_used_directory(ros, tmp_path):
    client, env = ros
    bag = tmp_path / "node_bag"
    pub = client.node.create_publisher(Float64, "/bench/value", qos.reliable_qos())
    proc = _recorder_node(env, f"output:={bag}", "topics:=[/bench/value]", "compression:=lz4")
    try:
        assert wait_matched(client.executor, [pub]), "recorder_node did not subscribe"
        for k in range(10):
            pub.publish(Float64(data=float(k)))
        assert pub.wait_for_all_acked(Duration(seconds=ACK_S))
    finally:
        code, err = end(proc, signal.SIGTERM)
    assert code == 0, err
    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(bag) as reader:
        assert [store.deserialize_cdr(raw, c.msgtype).data for c, _, raw in reader.messages()] == list(range(10))
    with open(next(bag.glob("*.mcap")), "rb") as stream:
        assert {c.compression for c in make_reader(stream).get_summary().chunk_indexes} == {"lz4"}
    again = _recorder_node(env, f"output:={bag}")
    out, err = again.communicate(timeout=60)
    assert again.returncode == 1
    lines = [line for line in (out + err).splitlines() if line.strip()]
    assert len(lines) == 1 and "FATAL" in lines[0] and "not empty" in lines[0], lines


@pytest.mark.ros
def test_all_records_topics_that_appear_later(ros, tmp_path):
    client, env = ros
    bag = tmp_path / "bag"
    proc = start_recorder(bag, env, "--all")
    try:
        early = client.node.create_publisher(Float64, "/early", qos.reliable_qos())
        assert wait_matched(client.executor, [early])
        early.publish(Float64(data=1.0))
        late = client.node.create_publisher(MarkerArray, "/late/markers", qos.OBSTACLES_QOS)
        assert wait_matched(client.executor, [late])
        late.publish(spheres_to_marker_array([Sphere(3, (0.0, 0.5, 0.4), 0.05)]))
        assert early.wait_for_all_acked(Duration(seconds=ACK_S)) and late.wait_for_all_acked(Duration(seconds=ACK_S))
        # like ros2 bag record -a: the log and the parameter events are topics too
        client.node.declare_parameter("recorded_setting", 1.5)
        client.node.get_logger().info("a line for /rosout")
        client.spin_until(lambda: False, 2.0)
    finally:
        code, err = end(proc)
    assert code == 0, err
    info = open_bag(bag)
    counts = {t.name: t.message_count for t in info.metadata.topics}
    assert counts.get("/early") == 1 and counts.get("/late/markers") == 1, counts
    assert counts.get("/rosout", 0) >= 1 and counts.get("/parameter_events", 0) >= 1, counts


@pytest.mark.ros
def test_recorder_node_on_use_sim_time_logs_the_sim_clock(ros, tmp_path):
    """``-p use_sim_time:=true``: log_time is the /clock time at reception (as ``ros2 bag record
    --use-sim-time``), not the wall-clock receive time."""
    client, env = ros
    bag = tmp_path / "sim_time_bag"
    clock_pub = client.node.create_publisher(Clock, "/clock", QoSProfile(depth=1))
    pub = client.node.create_publisher(Float64, "/bench/value", qos.reliable_qos())
    proc = _recorder_node(env, f"output:={bag}", "topics:=[/bench/value]", "use_sim_time:=true")
    try:
        assert wait_matched(client.executor, [pub, clock_pub]), "recorder_node did not subscribe"
        for sim_s, values in ((1000, range(5)), (2000, range(5, 10))):
            clock = Clock()
            clock.clock.sec = sim_s
            for _ in range(20):  # the clock first, long enough for the recorder's time source to take it
                clock_pub.publish(clock)
                spin_until(client.executor, lambda: False, 0.05)
            for k in values:
                pub.publish(Float64(data=float(k)))
            assert pub.wait_for_all_acked(Duration(seconds=ACK_S))
    finally:
        code, err = end(proc, signal.SIGTERM)
    assert code == 0, err
    with open(next(bag.glob("*.mcap")), "rb") as stream:
        log_times = [m.log_time for _, _, m in make_reader(stream).iter_messages(topics=["/bench/value"])]
    assert log_times == [1000 * 10**9] * 5 + [2000 * 10**9] * 5
