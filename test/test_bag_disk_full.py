"""A full disk (ENOSPC, simulated: the bag file's writes fail after a byte budget, as a tiny
tmpfs needs root): the writer raises one BagWriteError saying how many messages the bag keeps,
the bag left reads back with exactly those (a gap-free prefix, nothing half written), and the
recorder stops with one ERROR line and exit status 1."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from mcap_ros2._dynamic import serialize_dynamic
from rclpy.duration import Duration
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from bag_check import stream_numbers, wait_matched
from ros_env import ClientNode, client_in_domain
from snake_head_msgs_py import topics
from snake_head_sim.bag import msgdefs, writer as writer_module
from snake_head_sim.bag.reader import iter_messages, open_bag
from snake_head_sim.bag.writer import BagWriteError, BagWriter

BUDGET = 300_000  # bytes the "disk" takes before ENOSPC: a few chunks of 8 KiB
# bytes for the recorder (1 MiB chunks): two chunks of the ~3.9 MB its 6,000 joint states need
RECORDER_BUDGET = 2_500_000
_PATCH = """
import errno
from snake_head_sim.bag import writer

def full_after(budget):
    original = writer._DirectFile.write

    def write(self, data):
        used = getattr(writer, "_used", 0)
        if used + len(data) > budget:
            raise OSError(errno.ENOSPC, "No space left on device")
        writer._used = used + len(data)
        return original(self, data)

    writer._DirectFile.write = write
"""


def _full_after(monkeypatch, budget: int) -> None:
    namespace: dict = {}
    exec(_PATCH, namespace)  # the same patch the recorder process gets
    monkeypatch.setattr(writer_module, "_used", 0, raising=False)
    original = writer_module._DirectFile.write
    namespace["full_after"](budget)
    patched = writer_module._DirectFile.write
    writer_module._DirectFile.write = original
    monkeypatch.setattr(writer_module._DirectFile, "write", patched)


def _encoder():
    name = "sensor_msgs/msg/JointState"
    return serialize_dynamic(name, msgdefs.message_definition(name))[name]


def _numbers(bag: Path) -> list[int]:
    """position[0] of every message of the bag's one file, up to where it was cut."""
    (path,) = bag.glob("*.mcap")
    return stream_numbers(path)[0]


def test_the_writer_stops_once_and_leaves_a_readable_prefix(tmp_path, monkeypatch):
    _full_after(monkeypatch, BUDGET)
    encode = _encoder()
    bag = tmp_path / "bag"
    written, error = 0, None
    with BagWriter(bag, chunk_size=8192, compression="none") as writer:
        index = writer.add_topic(topics.JOINT_STATES, "sensor_msgs/msg/JointState", [])
        for k in range(20_000):
            msg = {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""}, "name": ["a"] * 16,
                   "position": [float(k)] * 16, "velocity": [], "effort": []}
            try:
                writer.write(index, encode(msg), 10**18 + k * 1000)
            except BagWriteError as exc:
                error = exc
                break
            written += 1
        with pytest.raises(BagWriteError) as again:  # and on every later call, the same error
            writer.write(index, b"", 0)
        writer.close()  # quiet: the bag was left readable at the error
    assert error is not None and again.value is error and error.reason == "No space left on device"
    kept = error.kept
    assert 0 < kept < written < 20_000
    assert f"keeps the {kept} messages" in str(error) and "\n" not in str(error)
    (path,) = bag.glob("*.mcap")
    info = open_bag(bag)
    assert info.files[0].lost_bytes == 0 and info.metadata.message_count == kept  # cut at a chunk's end
    assert sum(1 for _ in iter_messages(info)) == kept
    assert _numbers(bag) == list(range(kept))  # the file holds exactly those, in order
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["message_count"] == kept and not (bag / "metadata.yaml.tmp").exists()
    assert path.stat().st_size <= BUDGET


class Client(ClientNode):
    def __init__(self, domain: int) -> None:
        super().__init__(domain, "disk_full_test")


@pytest.mark.ros
def test_the_recorder_stops_in_one_error_line_and_the_bag_reads_back(tmp_path):
    bag = tmp_path / "bag"
    script = _PATCH + (f"\nfull_after({RECORDER_BUDGET})\nimport sys\nfrom snake_head_sim.cli.main import main\n"
                       f"sys.exit(main(['record', '--output', {str(bag)!r}, '--topics', {topics.JOINT_STATES!r}, "
                       "'--compression', 'none']))\n")
    with client_in_domain(tmp_path, Client) as (client, env):
        profile = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=6000, reliability=ReliabilityPolicy.RELIABLE)
        pub = client.node.create_publisher(JointState, topics.JOINT_STATES, profile)
        proc = subprocess.Popen([sys.executable, "-c", script], env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        try:
            assert wait_matched(client.executor, [pub]), "recorder did not subscribe"
            names = [f"joint_{i + 1}" for i in range(16)]
            for k in range(6000):
                pub.publish(JointState(name=names, position=[float(k)] * 16, velocity=[0.0] * 16, effort=[0.0] * 16))
            pub.wait_for_all_acked(Duration(seconds=30))
            _, err = proc.communicate(timeout=120)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
    assert proc.returncode == 1, err
    lines = [line for line in err.splitlines() if "[ERROR]" in line or "Traceback" in line or "Error" in line]
    assert len(lines) == 1 and "[ERROR]" in lines[0] and "No space left on device" in lines[0], err
    kept = int(lines[0].split("keeps the ")[1].split()[0])
    assert 0 < kept < 6000
    assert _numbers(bag) == list(range(kept))
    info = subprocess.run([sys.executable, "-m", "snake_head_sim.cli.main", "bag-info", str(bag)], capture_output=True,
                          text=True, timeout=60, env=env)
    assert info.returncode == 0 and f"Messages:          {kept}" in info.stdout, info.stdout + info.stderr
