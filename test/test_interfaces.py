"""The interface packages that are not on the registries (tf2_msgs, control_msgs), as the
environment has them: built from interfaces/ by tools/build_interfaces.sh, or a ROS 2 install's.
They import, serialise, carry upstream's type hashes (test/data/interface_type_hashes.json, with
their source) and work over DDS: a FollowJointTrajectory action round trip in one process."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

UPSTREAM = json.loads((Path(__file__).parent / "data" / "interface_type_hashes.json").read_text())["hashes"]


def test_tfmessage_imports_and_round_trips():
    from geometry_msgs.msg import TransformStamped
    from rclpy.serialization import deserialize_message, serialize_message
    from tf2_msgs.msg import TF2Error, TFMessage

    transform = TransformStamped()
    transform.header.frame_id = "world"
    transform.header.stamp.sec = 12
    transform.child_frame_id = "link_1"
    transform.transform.translation.x = 0.25
    transform.transform.rotation.z = 0.5
    transform.transform.rotation.w = 0.75 ** 0.5
    message = TFMessage(transforms=[transform, TransformStamped(child_frame_id="link_2")])
    back = deserialize_message(serialize_message(message), TFMessage)
    assert back == message
    assert back.transforms[0].child_frame_id == "link_1"
    assert TF2Error.LOOKUP_ERROR == 1


def test_follow_joint_trajectory_imports_and_round_trips():
    from builtin_interfaces.msg import Duration
    from control_msgs.action import FollowJointTrajectory
    from control_msgs.msg import JointComponentTolerance, JointTolerance
    from rclpy.serialization import deserialize_message, serialize_message
    from trajectory_msgs.msg import JointTrajectoryPoint

    goal = FollowJointTrajectory.Goal()
    goal.trajectory.joint_names = ["joint_1", "joint_2"]
    goal.trajectory.points = [
        JointTrajectoryPoint(positions=[0.0, 0.1], time_from_start=Duration(sec=0)),
        JointTrajectoryPoint(positions=[0.2, 0.3], velocities=[0.0, 0.0], time_from_start=Duration(sec=1)),
    ]
    goal.path_tolerance = [JointTolerance(name="joint_1", position=0.05, velocity=-1.0)]
    goal.component_goal_tolerance = [JointComponentTolerance(
        joint_name="base", component=JointComponentTolerance.TRANSLATION, position=0.01)]
    goal.goal_time_tolerance = Duration(sec=0, nanosec=500_000_000)
    assert deserialize_message(serialize_message(goal), FollowJointTrajectory.Goal) == goal

    result = FollowJointTrajectory.Result(
        error_code=FollowJointTrajectory.Result.PATH_TOLERANCE_VIOLATED, error_string="joint_1 0.07 rad off")
    assert deserialize_message(serialize_message(result), FollowJointTrajectory.Result) == result
    assert FollowJointTrajectory.Result.SUCCESSFUL == 0
    assert FollowJointTrajectory.Result.GOAL_TOLERANCE_VIOLATED == -5


def _installed_hashes(package: str, kind: str, name: str) -> dict[str, str]:
    """The type hashes of share/PACKAGE/KIND/NAME.json (rosidl_generator_type_description's output,
    found through ament_index like every other message definition)."""
    from ament_index_python.packages import get_package_share_directory

    path = Path(get_package_share_directory(package)) / kind / f"{name}.json"
    return {entry["type_name"]: entry["hash_string"] for entry in json.loads(path.read_text())["type_hashes"]}


@pytest.mark.parametrize(("package", "kind", "name"), [
    ("tf2_msgs", "msg", "TFMessage"),
    ("tf2_msgs", "msg", "TF2Error"),
    ("control_msgs", "msg", "JointTolerance"),
    ("control_msgs", "msg", "JointComponentTolerance"),
    ("control_msgs", "action", "FollowJointTrajectory"),
])
def test_type_hashes_are_upstreams(package, kind, name):
    installed = _installed_hashes(package, kind, name)
    ours = {type_name: hash_ for type_name, hash_ in installed.items() if type_name.startswith(f"{package}/")}
    assert f"{package}/{kind}/{name}" in ours
    for type_name, hash_ in ours.items():
        assert hash_ == UPSTREAM[type_name], type_name


def test_hash_of_a_nested_wheel_type_matches_the_wheel():
    """The hashes the build recorded for the wheels' types it refers to are the wheels' own (the
    generator read the wheels' definitions, not other copies)."""
    installed = _installed_hashes("control_msgs", "action", "FollowJointTrajectory")
    wheel = _installed_hashes("trajectory_msgs", "msg", "JointTrajectory")
    assert installed["trajectory_msgs/msg/JointTrajectory"] == wheel["trajectory_msgs/msg/JointTrajectory"]


@pytest.mark.ros
def test_follow_joint_trajectory_action_over_dds(tmp_path):
    """An ActionServer and an ActionClient of FollowJointTrajectory in one process on a domain of
    the test's own: a goal accepted, its feedback and result delivered, a goal rejected; the
    action's topics and /tf carry upstream's type hashes on the wire."""
    from control_msgs.action import FollowJointTrajectory
    from rclpy.action import ActionClient, ActionServer, GoalResponse
    from tf2_msgs.msg import TFMessage
    from trajectory_msgs.msg import JointTrajectoryPoint

    from ros_env import ClientNode, client_in_domain

    def goal_callback(goal):
        return GoalResponse.ACCEPT if goal.trajectory.joint_names else GoalResponse.REJECT

    def execute(handle):
        feedback = FollowJointTrajectory.Feedback()
        feedback.joint_names = list(handle.request.trajectory.joint_names)
        feedback.actual.positions = [0.0] * len(feedback.joint_names)
        handle.publish_feedback(feedback)
        handle.succeed()
        return FollowJointTrajectory.Result(
            error_code=FollowJointTrajectory.Result.SUCCESSFUL, error_string="")

    with client_in_domain(tmp_path, lambda domain: ClientNode(domain, "fjt_round_trip")) as (client, _):
        node = client.node
        server = ActionServer(node, FollowJointTrajectory, "follow_joint_trajectory", execute,
                              goal_callback=goal_callback)
        action = ActionClient(node, FollowJointTrajectory, "follow_joint_trajectory")
        tf_publisher = node.create_publisher(TFMessage, "tf", 10)
        try:
            assert client.spin_until(lambda: action.server_is_ready(), timeout=10.0)

            goal = FollowJointTrajectory.Goal()
            goal.trajectory.joint_names = ["joint_1", "joint_2"]
            goal.trajectory.points = [JointTrajectoryPoint(positions=[0.1, 0.2])]
            feedback = []
            sent = action.send_goal_async(goal, feedback_callback=lambda message: feedback.append(message))
            assert client.spin_until(sent.done, timeout=10.0)
            handle = sent.result()
            assert handle.accepted
            result = handle.get_result_async()
            assert client.spin_until(result.done, timeout=10.0)
            assert result.result().result.error_code == FollowJointTrajectory.Result.SUCCESSFUL
            assert client.spin_until(lambda: feedback, timeout=5.0)
            assert feedback[0].feedback.joint_names == ["joint_1", "joint_2"]

            rejected = action.send_goal_async(FollowJointTrajectory.Goal())
            assert client.spin_until(rejected.done, timeout=10.0)
            assert not rejected.result().accepted

            # the hashes the endpoints announce: the compiled type support's, what peers compare
            endpoints = {
                "/tf": "tf2_msgs/msg/TFMessage",
                "/follow_joint_trajectory/_action/feedback":
                    "control_msgs/action/FollowJointTrajectory_FeedbackMessage",
            }
            for topic, type_name in endpoints.items():
                infos = node.get_publishers_info_by_topic(topic)
                assert infos, topic
                assert str(infos[0].topic_type_hash) == UPSTREAM[type_name], topic
        finally:
            node.destroy_publisher(tf_publisher)
            action.destroy()
            server.destroy()
