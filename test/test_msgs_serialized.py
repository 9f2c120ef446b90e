"""Fixed-layout messages sent as bytes (snake_head_msgs_py.serialized) against the codecs they
stand for: decoded, the bytes are the codec's message, send after send."""

from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import PolygonStamped, PoseStamped
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from snake_head_msgs_py import base_pose_to_msg, joint_state_to_msg, polygon_stamped
from snake_head_msgs_py.serialized import BasePoseBytes, JointStateBytes, PolygonBytes, SnakeTfBytes, Template
from snake_head_msgs_py.tf import snake_tf
from snake_head_planner.model.frames import link_frame_ids
from snake_head_planner.model.kinematics import link_frames

SENDS = 300  # seeded states per message type


def _stamps(rng: np.random.Generator) -> list[int]:
    return [0, 1, 999_999_999, 1_000_000_000, 2**31 * 1_000_000_000 - 1] + list(rng.integers(0, 10**15, SENDS))


def test_joint_states(robot):
    rng = np.random.default_rng(1)
    encode = JointStateBytes(robot.joint_names)
    for stamp in _stamps(rng):
        q, qd, tau = rng.normal(size=(3, robot.n_joints)) * 10.0 ** rng.integers(-8, 3)
        want = joint_state_to_msg(robot.joint_names, q, qd, tau, int(stamp))
        assert deserialize_message(encode(q, qd, tau, int(stamp)), JointState) == want


def test_base_poses(robot):
    rng = np.random.default_rng(2)
    encode = BasePoseBytes("odom")
    for stamp in _stamps(rng):
        frame = link_frames(robot, rng.uniform(-1.0, 1.0, robot.n_joints))[int(rng.integers(robot.n_links))]
        frame[:3, 3] += rng.normal(size=3)
        want = base_pose_to_msg(frame, int(stamp), "odom")
        assert deserialize_message(encode(frame, int(stamp)), PoseStamped) == want


@pytest.mark.parametrize("prefix", ["", "robot1/"])
def test_tf(robot, prefix):
    """The sim's TF bytes, with its frame_prefix (the link frames of a robot that shares /tf)."""
    rng = np.random.default_rng(3)
    frames = link_frame_ids(robot.link_names, prefix)
    encode = SnakeTfBytes(frames, robot.link_lengths, robot.joint_axes, "world")
    for stamp in _stamps(rng):
        q = rng.uniform(robot.lower_limits, robot.upper_limits)
        base = link_frames(robot, rng.uniform(-1.0, 1.0, robot.n_joints))[int(rng.integers(robot.n_links))]
        want = snake_tf(frames, robot.link_lengths, robot.joint_axes, q, base, int(stamp), "world")
        got = deserialize_message(encode(q, base, int(stamp)), TFMessage)
        assert got == want
    assert [t.child_frame_id for t in got.transforms] == [prefix + n for n in robot.link_names]
    assert [t.header.frame_id for t in got.transforms] == ["world"] + [prefix + n for n in robot.link_names[:-1]]


def test_polygons():
    """The support polygon's bytes: each vertex count's template, send after send, decodes to the
    codec's message as rclpy sends it (float32 coordinates rounded as rclpy rounds them)."""
    rng = np.random.default_rng(5)
    encode = PolygonBytes("odom")
    for stamp in _stamps(rng):
        k = int(rng.integers(1, 12))
        vertices = rng.normal(size=(k, 2)) * 10.0 ** rng.integers(-9, 4)
        z = float(rng.choice([0.0, -0.0215, rng.normal()]))
        # the codec's message as it arrives (rclpy rounds the Point32 values to float32 as it serializes)
        sent = serialize_message(polygon_stamped(vertices, int(stamp), "odom", z=z))
        want = deserialize_message(sent, PolygonStamped)
        assert deserialize_message(encode(vertices, int(stamp), z=z), PolygonStamped) == want
    assert deserialize_message(encode(np.zeros((0, 2)), 5), PolygonStamped) == polygon_stamped([], 5, "odom")
    for bad in (np.full((3, 2), np.nan), np.full((3, 2), 1e39)):
        with pytest.raises(ValueError, match="polygon vertices"):
            encode(bad, 0)
    with pytest.raises(ValueError, match="stamp"):
        encode(np.zeros((3, 2)), -1)


def test_bad_values_are_refused_as_the_codecs_refuse_them(robot):
    zero = np.zeros(robot.n_joints)
    nan = np.full(robot.n_joints, np.nan)
    with pytest.raises(ValueError, match="joint state positions"):
        JointStateBytes(robot.joint_names)(nan, zero, zero, 0)
    with pytest.raises(ValueError, match="base frame"):
        BasePoseBytes("world")(np.full((4, 4), np.inf), 0)
    with pytest.raises(ValueError, match="finite joint angles"):
        SnakeTfBytes(robot.link_names, robot.link_lengths, robot.joint_axes)(nan, np.eye(4), 0)
    with pytest.raises(ValueError, match="stamp"):
        JointStateBytes(robot.joint_names)(zero, zero, zero, -1)


def test_the_template_is_the_serialization_it_walked():
    """Template's walk ends where rclpy's payload ends, and an untouched template is rclpy's bytes
    (but for padding, which rclpy leaves uninitialised: compared decoded)."""
    msg = snake_tf([f"link_{i}" for i in range(1, 4)], np.ones(2), np.eye(3)[:2], np.zeros(2), np.eye(4), 5)
    template = Template(msg)
    assert len(template.to_bytes()) == len(serialize_message(msg))
    assert deserialize_message(template.to_bytes(), TFMessage) == msg
    with pytest.raises(ValueError, match="no field"):
        template.index(["transforms[9].header.stamp.sec"], "<i4")


def test_robot_markers(robot):
    """Every layout (ZMP or not, 0-8 polygon vertices), each sent several times."""
    from visualization_msgs.msg import MarkerArray

    from snake_head_msgs_py import robot_markers_to_msg
    from snake_head_msgs_py.serialized import RobotMarkersBytes

    rng = np.random.default_rng(4)
    options = {"n_base_links": robot.n_base_links, "ground_z": robot.ground_z}
    encode = RobotMarkersBytes(robot.link_lengths, robot.section, "world", **options)
    for stamp in _stamps(rng)[:150]:
        frames = link_frames(robot, rng.uniform(-1.0, 1.0, robot.n_joints))
        zmp = None if rng.random() < 0.3 else rng.normal(size=2)
        k = int(rng.integers(0, 9))
        polygon = None if k == 0 and rng.random() < 0.5 else rng.normal(size=(k, 2))
        want = robot_markers_to_msg(frames, robot.link_lengths, robot.section, int(stamp), "world", zmp=zmp,
                                    support_polygon=polygon, **options)
        # as a subscriber gets it: the colours are float32 on the wire either way
        received = deserialize_message(serialize_message(want), MarkerArray)
        assert deserialize_message(encode(frames, int(stamp), zmp, polygon), MarkerArray) == received
    with pytest.raises(ValueError, match="link frames"):
        encode(np.full((robot.n_links, 4, 4), np.nan), 0)


def test_stability_and_zmp():
    """Reports of 1-4 support and 0-3 contact vertices: each of the 16 layouts sent several times."""
    from geometry_msgs.msg import PointStamped
    from std_msgs.msg import Float64MultiArray

    from snake_head_msgs_py import StabilityReport, point_stamped, stability_to_msg
    from snake_head_msgs_py.serialized import PointBytes, StabilityBytes

    rng = np.random.default_rng(6)
    encode, encode_zmp = StabilityBytes(), PointBytes("world")

    def ccw(n):
        a = np.sort(rng.uniform(0.0, 2 * np.pi, n))
        return np.column_stack((np.cos(a), np.sin(a))) * rng.uniform(0.01, 1.0)

    for stamp in _stamps(rng):
        cop = rng.normal(size=2) if rng.random() < 0.8 else np.full(2, np.nan)
        report = StabilityReport(
            stamp_ns=int(stamp), zmp=rng.normal(size=2), com=rng.normal(size=2), zmp_margin=float(rng.normal()),
            com_margin=float(rng.normal()), stable=bool(rng.random() < 0.5),
            support_polygon=ccw(int(rng.integers(1, 5))), cop=cop,
            cop_margin=float(rng.normal()) if np.isfinite(cop[0]) else float("nan"),
            contact_polygon=ccw(int(rng.integers(0, 4))))
        got = deserialize_message(encode(report), Float64MultiArray)
        want = stability_to_msg(report)
        assert got.layout == want.layout
        np.testing.assert_array_equal(np.array(got.data), np.array(want.data))  # NaN where the codec has NaN
        xyz = np.append(report.zmp, 0.0215)
        assert deserialize_message(encode_zmp(xyz, int(stamp)), PointStamped) == point_stamped(xyz, int(stamp))
