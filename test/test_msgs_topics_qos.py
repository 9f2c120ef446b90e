"""Topic names, QoS profiles and the no-node property of snake_head_msgs_py."""

import subprocess
import sys

import pytest
from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy

from snake_head_msgs_py import qos, topics

SPEC_TOPICS = {
    "GOAL": "/snake_head/goal",
    "JOINT_TRAJECTORY": "/snake_head/joint_trajectory",
    "PLAN_STATUS": "/snake_head/plan_status",
    "BACKBONE": "/snake_head/backbone",
    "PLAN_MARKERS": "/snake_head/plan_markers",
    "JOINT_STATES": "/joint_states",
    "STABILITY": "/snake_head/stability",
    "ZMP": "/snake_head/zmp",
    "SUPPORT_POLYGON": "/snake_head/support_polygon",
    "MIN_OBSTACLE_DISTANCE": "/snake_head/min_obstacle_distance",
    "OBSTACLES": "/snake_head/obstacles",
    "CLOCK": "/clock",
    "ROBOT_MARKERS": "/snake_head/robot_markers",  # viewers without TF
    "BASE_POSE": "/snake_head/base_pose",  # the planner aims from where the base is
    "SIM_STATUS": "/snake_head/sim_status",  # the executor's answer about each trajectory
    "DIAGNOSTICS": "/diagnostics",  # the nodes' health, diagnostic_updater's topic
    "TF": "/tf",
    "ROBOT_DESCRIPTION": "/robot_description",
}
LATCHED = {"PLAN_STATUS", "BACKBONE", "PLAN_MARKERS", "OBSTACLES", "SIM_STATUS", "ROBOT_DESCRIPTION"}
# histories as deep as a burst of goals and their statuses (a keep-last history drops its oldest)
BURST = {"GOAL", "PLAN_STATUS", "SIM_STATUS"}


@pytest.mark.parametrize("constant, name", sorted(SPEC_TOPICS.items()))
def test_topic_names_match_spec(constant, name):
    assert getattr(topics, constant) == name


def test_world_frame():
    assert topics.WORLD_FRAME == "world"


def test_type_by_topic_covers_every_topic():
    assert set(topics.TYPE_BY_TOPIC) == set(SPEC_TOPICS.values())
    from visualization_msgs.msg import MarkerArray

    assert topics.TYPE_BY_TOPIC[topics.OBSTACLES] is MarkerArray


def test_qos_by_topic_covers_every_topic():
    assert set(qos.QOS_BY_TOPIC) == set(SPEC_TOPICS.values())
    for constant in SPEC_TOPICS:
        assert qos.QOS_BY_TOPIC[getattr(topics, constant)] is getattr(qos, constant + "_QOS")


@pytest.mark.parametrize("constant", sorted(set(SPEC_TOPICS) - {"CLOCK"}))
def test_reliable_and_latched_profiles(constant):
    profile = getattr(qos, constant + "_QOS")
    assert profile.reliability == ReliabilityPolicy.RELIABLE
    assert profile.history == HistoryPolicy.KEEP_LAST
    latched = DurabilityPolicy.TRANSIENT_LOCAL if constant in LATCHED else DurabilityPolicy.VOLATILE
    assert profile.durability == latched
    if constant in BURST:
        assert profile.depth == 1000
    elif constant == "TF":
        assert profile.depth == 100  # tf2's broadcasters
    elif constant in LATCHED:
        assert 1 <= profile.depth <= 10
    else:
        assert profile.depth == 10


def test_clock_profile_is_rclcpp_clock_qos():
    assert qos.CLOCK_QOS.reliability == ReliabilityPolicy.BEST_EFFORT
    assert qos.CLOCK_QOS.durability == DurabilityPolicy.VOLATILE
    assert qos.CLOCK_QOS.depth == 1


def test_profiles_are_distinct_objects():
    profiles = list(qos.QOS_BY_TOPIC.values())
    assert len({id(p) for p in profiles}) == len(profiles)


def test_mappings_are_read_only():
    with pytest.raises(TypeError):
        qos.QOS_BY_TOPIC["/x"] = qos.GOAL_QOS  # type: ignore[index]


def test_import_does_not_initialise_rclpy_or_create_nodes():
    code = (
        "import rclpy, snake_head_msgs_py as m\n"
        "m.goal_to_msg([0, 0, 0], [1, 0, 0])\n"
        "assert not rclpy.ok(), 'rclpy was initialised'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)
