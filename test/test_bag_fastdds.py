"""The Fast DDS profile that replay and the recorder give themselves: well-formed XML with the
asked settings, set only for the block and never over the user's own configuration."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

from snake_head_sim.bag.fastdds import PROFILES_ENV, profile_in_environment, profile_xml


def _profiles(text: str) -> ET.Element:
    return ET.fromstring(text).find("{*}profiles")


def test_profile_xml_holds_the_asked_settings():
    root = _profiles(profile_xml(heartbeat_period_s=0.05, reader_max_samples=123_456))
    period = root.find("{*}data_writer/{*}times/{*}heartbeatPeriod")
    assert (period.find("{*}sec").text, period.find("{*}nanosec").text) == ("0", "50000000")
    limits = root.find("{*}data_reader/{*}topic/{*}resourceLimitsQos")
    assert limits.find("{*}max_samples").text == limits.find("{*}max_samples_per_instance").text == "123456"
    assert root.find("{*}data_reader").get("is_default_profile") == "true"
    assert _profiles(profile_xml(heartbeat_period_s=2.5)).find(".//{*}heartbeatPeriod/{*}sec").text == "2"
    assert not list(_profiles(profile_xml()))
    with pytest.raises(ValueError, match="-1"):
        profile_xml(heartbeat_period_s=-1)
    with pytest.raises(ValueError, match="0"):
        profile_xml(reader_max_samples=0)


def test_profile_is_set_for_the_block_only(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    environ = {"RMW_IMPLEMENTATION": "rmw_fastrtps_cpp"}
    with profile_in_environment(environ, reader_max_samples=10) as path:
        assert environ[PROFILES_ENV] == str(path) and "<max_samples>10<" in path.read_text()
    assert PROFILES_ENV not in environ and not path.exists()


@pytest.mark.parametrize("environ", [{PROFILES_ENV: "/etc/mine.xml"}, {"FASTDDS_DEFAULT_PROFILES_FILE": "/x.xml"},
                                     {"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}])
def test_the_users_configuration_is_left_alone(tmp_path, monkeypatch, environ):
    monkeypatch.chdir(tmp_path)
    before = dict(environ)
    with profile_in_environment(environ, heartbeat_period_s=0.05) as path:
        assert path is None and environ == before


def test_a_profile_file_in_the_working_directory_is_left_alone(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "DEFAULT_FASTRTPS_PROFILES.xml").write_text("<dds/>")
    environ = {}
    with profile_in_environment(environ, heartbeat_period_s=0.05) as path:
        assert path is None and environ == {}


HOLD_SCRIPT = """
import sys, time
from snake_head_sim.bag.fastdds import profile_in_environment
n, profile = int(sys.argv[1]), sys.argv[2] == "profile"

def run():
    import rclpy
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Int32
    qos = QoSProfile(depth=2 * n, reliability=ReliabilityPolicy.RELIABLE)
    contexts = [rclpy.Context(), rclpy.Context()]
    for c in contexts:
        rclpy.init(context=c)
    sub = rclpy.create_node("holder", context=contexts[0]).create_subscription(Int32, "/n", lambda m: None, qos, raw=True)
    pub = rclpy.create_node("sender", context=contexts[1]).create_publisher(Int32, "/n", qos)
    deadline = time.monotonic() + 20.0
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.5)
    for k in range(n):
        pub.publish(Int32(data=k))
    acked = pub.wait_for_all_acked(Duration(seconds=10))
    taken = 0
    with sub.handle:
        while sub.handle.take_message(sub.msg_type, True) is not None:
            taken += 1
    print(acked, taken)

if profile:
    with profile_in_environment(reader_max_samples=10 * n):
        run()
else:
    run()
"""


@pytest.mark.ros
@pytest.mark.parametrize("profile", ["profile", "none"])
def test_readers_hold_what_their_depth_asks_only_with_the_profile(tmp_path, profile):
    """8,000 unread messages for a subscription of depth 16,000 that nobody takes from: Fast DDS's
    default limit keeps 5,000 and acknowledges nothing more; the profile's limit keeps all."""
    import subprocess
    import sys

    from ros_env import isolated_domain

    with isolated_domain(tmp_path / "ros_log") as (_, env):
        out = subprocess.run([sys.executable, "-c", HOLD_SCRIPT, "8000", profile], env=env, capture_output=True,
                             text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    acked, taken = out.stdout.split()
    assert (acked, taken) == (("True", "8000") if profile == "profile" else ("False", "5000"))
