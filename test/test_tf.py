"""TF of the snake and its robot_description: the link frames as robot_state_publisher sends them."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from tf2_msgs.msg import TFMessage

from snake_head_msgs_py import topics
from snake_head_msgs_py.tf import snake_tf, transforms_from_msg
from snake_head_planner.model.kinematics import link_frames
from snake_head_sim.core.urdf import robot_urdf


def _chain(transforms: dict, names, world: str = "world") -> np.ndarray:
    """(17, 4, 4) world frames composed along the tree, parent to child."""
    frames, current = [], transforms[(world, names[0])]
    frames.append(current)
    for parent, child in zip(names[:-1], names[1:]):
        current = current @ transforms[(parent, child)]
        frames.append(current)
    return np.array(frames)


def test_the_tree_composes_to_the_core_link_frames(robot):
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(robot.lower_limits, robot.upper_limits)
        base = link_frames(robot, rng.uniform(-0.3, 0.3, robot.n_joints))[5]  # any rigid pose
        msg = deserialize_message(serialize_message(
            snake_tf(robot.link_names, robot.link_lengths, robot.joint_axes, q, base, 1_234_000_007)), TFMessage)
        assert len(msg.transforms) == robot.n_links
        assert {(t.header.stamp.sec, t.header.stamp.nanosec) for t in msg.transforms} == {(1, 234_000_007)}
        frames = _chain(transforms_from_msg(msg), robot.link_names)
        np.testing.assert_allclose(frames, link_frames(robot, q, base), atol=1e-12)


def test_the_tree_follows_the_urdf_joints(robot):
    """Each link_i -> link_{i+1} transform at angle 0 is the URDF joint's origin, and rotating
    the joint turns the child about the URDF axis."""
    joints = ET.fromstring(robot_urdf(robot)).findall("joint")
    q = np.full(robot.n_joints, 0.3)
    transforms = transforms_from_msg(snake_tf(robot.link_names, robot.link_lengths, robot.joint_axes, q,
                                              np.eye(4), 0))
    for joint in joints:
        parent, child = joint.find("parent").get("link"), joint.find("child").get("link")
        m = transforms[(parent, child)]
        np.testing.assert_allclose(m[:3, 3], [float(v) for v in joint.find("origin").get("xyz").split()], atol=1e-15)
        axis = np.array([float(v) for v in joint.find("axis").get("xyz").split()])
        np.testing.assert_allclose(m[:3, :3] @ axis, axis, atol=1e-12)  # the axis is what it turns about
        assert np.trace(m[:3, :3]) == pytest.approx(1 + 2 * np.cos(0.3))


def test_a_bad_state_has_no_tree(robot):
    with pytest.raises(ValueError, match="16 finite joint angles"):
        snake_tf(robot.link_names, robot.link_lengths, robot.joint_axes, np.full(16, np.nan), np.eye(4), 0)
    with pytest.raises(ValueError, match="base frame"):
        snake_tf(robot.link_names, robot.link_lengths, robot.joint_axes, np.zeros(16), np.eye(3), 0)


@pytest.mark.ros
def test_the_sim_publishes_tf_and_its_robot_description(tmp_path, robot):
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from ros_env import isolated_domain
    from ros_system import START_S, Graph, System
    from snake_head_msgs_py import qos
    from snake_head_msgs_py.stamps import ns_from_time

    with isolated_domain(tmp_path / "ros_log") as (domain, env):
        graph = Graph(domain)
        system = System(env, tmp_path, graph)
        tfs: list[TFMessage] = []
        states: dict[int, JointState] = {}
        described: list[str] = []
        node = graph.node
        node.create_subscription(TFMessage, topics.TF, tfs.append, qos.TF_QOS)
        node.create_subscription(JointState, topics.JOINT_STATES,
                                 lambda m: states.__setitem__(ns_from_time(m.header.stamp), m), qos.JOINT_STATES_QOS)
        try:
            system.start_sim()  # the description is latched: a late subscriber still gets it
            node.create_subscription(String, topics.ROBOT_DESCRIPTION, lambda m: described.append(m.data),
                                     qos.ROBOT_DESCRIPTION_QOS)
            assert graph.spin_until(lambda: described and len(tfs) > 20, START_S)
            assert described == [robot_urdf(robot)]
            matched = 0
            for msg in tfs[-20:]:
                stamp = ns_from_time(msg.transforms[0].header.stamp)
                assert {ns_from_time(t.header.stamp) for t in msg.transforms} == {stamp}
                if stamp in states:
                    matched += 1
                    q = np.array(states[stamp].position)
                    frames = _chain(transforms_from_msg(msg), robot.link_names)
                    # every link resolvable from world, where the joint state puts it
                    np.testing.assert_allclose(frames, link_frames(robot, q, frames[0]), atol=1e-9)
            assert matched >= 10  # stamps are the joint states' own
        finally:
            system.close()
            graph.close()


def test_frame_prefixes_are_checked_and_name_the_links():
    from snake_head_planner.model.frames import frame_prefix, link_frame_ids

    assert link_frame_ids(("link_1", "link_2")) == ("link_1", "link_2")
    assert link_frame_ids(("link_1", "link_2"), "robot1/") == ("robot1/link_1", "robot1/link_2")
    for good in ("", "robot1/", "a/b_2/", "snake_"):
        assert frame_prefix(good) == good
    for bad in ("/robot1/", "robot1//", "1robot/", "robot 1/", "ro-bot/", None):
        with pytest.raises(ValueError, match="frame prefix must be empty or like 'robot1/'"):
            frame_prefix(bad)
