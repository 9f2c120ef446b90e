"""Goal codec: PoseStamped ↔ (head end point, unit end tangent), SPEC §3."""

import math

import numpy as np
import pytest
from geometry_msgs.msg import Point, Pose, PoseStamped, Quaternion
from hypothesis import given, strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Header

from snake_head_msgs_py import goal_from_msg, goal_id_from_msg, goal_to_msg, time_from_ns
from snake_head_msgs_py.goal import quaternion_from_x_axis, x_axis_from_quaternion

coords = st.floats(-10.0, 10.0, allow_nan=False)
vectors = st.tuples(coords, coords, coords)
tangents = vectors.filter(lambda v: math.hypot(*v) > 1e-3)


def _pose(position=(0.1, 0.2, 0.3), q=(0.0, 0.0, 0.0, 1.0), frame="world"):
    return PoseStamped(
        header=Header(frame_id=frame),
        pose=Pose(position=Point(x=position[0], y=position[1], z=position[2]),
                  orientation=Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])),
    )


def test_goal_to_msg_builds_the_expected_message():
    expected = PoseStamped(
        header=Header(stamp=time_from_ns(1_500_000_000), frame_id="world"),
        pose=Pose(position=Point(x=0.3, y=-0.1, z=0.4), orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)),
    )
    assert goal_to_msg([0.3, -0.1, 0.4], [2.0, 0.0, 0.0], stamp_ns=1_500_000_000) == expected


def test_goal_to_msg_quarter_turn_about_z():
    msg = goal_to_msg([0, 0, 0], [0, 1, 0])
    q = msg.pose.orientation
    h = math.sqrt(0.5)
    np.testing.assert_allclose([q.x, q.y, q.z, q.w], [0.0, 0.0, h, h], rtol=0, atol=1e-15)


@given(vectors, tangents)
def test_goal_round_trip_and_x_axis_is_tangent(position, tangent):
    msg = goal_to_msg(position, tangent, stamp_ns=7)
    unit = np.array(tangent) / np.linalg.norm(tangent)
    q = msg.pose.orientation
    assert math.isclose(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w, 1.0, abs_tol=1e-12)
    np.testing.assert_allclose(x_axis_from_quaternion([q.x, q.y, q.z, q.w]), unit, rtol=0, atol=1e-12)
    p, t = goal_from_msg(msg)
    np.testing.assert_array_equal(p, position)
    np.testing.assert_allclose(t, unit, rtol=0, atol=1e-12)
    assert math.isclose(float(np.linalg.norm(t)), 1.0, abs_tol=1e-15)
    # Re-encoding the decoded goal gives the same message; the wire form decodes equal.
    assert goal_to_msg(p, t, stamp_ns=7).pose.position == msg.pose.position
    assert deserialize_message(serialize_message(msg), PoseStamped) == msg


@pytest.mark.parametrize("eps", [0.0, 5e-324, 1e-300, 1.6e-155, 1e-12, 1e-8, 1e-4])
def test_near_antiparallel_tangent_is_exact(eps):
    tangent = np.array([-1.0, eps, -eps])
    q = quaternion_from_x_axis(tangent)
    assert math.isclose(float(np.linalg.norm(q)), 1.0, abs_tol=1e-15)
    np.testing.assert_allclose(x_axis_from_quaternion(q), tangent / np.linalg.norm(tangent), rtol=0, atol=1e-12)


@pytest.mark.parametrize("scale", [1e-8, 1e150, 1e300])
def test_tangent_and_quaternion_magnitude_do_not_matter(scale):
    tangent = np.array([-0.6, 0.0, 0.8])
    msg = goal_to_msg([0, 0, 0], scale * tangent)
    np.testing.assert_allclose(goal_from_msg(msg)[1], tangent, rtol=0, atol=1e-15)
    q = msg.pose.orientation
    big = _pose(q=(scale * q.x, scale * q.y, scale * q.z, scale * q.w))
    np.testing.assert_allclose(goal_from_msg(big)[1], tangent, rtol=0, atol=1e-15)


def test_orientation_is_deterministic():
    assert goal_to_msg([0, 0, 0], [0.3, -0.2, 0.9]) == goal_to_msg([0, 0, 0], [0.3, -0.2, 0.9])


def test_non_unit_quaternion_is_normalised_and_roll_ignored():
    h = math.sqrt(0.5)
    # 90° about z, scaled by 3: x-axis +y.
    _, t = goal_from_msg(_pose(q=(0.0, 0.0, 3 * h, 3 * h)))
    np.testing.assert_allclose(t, [0.0, 1.0, 0.0], atol=1e-15)
    # Pure roll about x leaves the tangent +x.
    _, t = goal_from_msg(_pose(q=(math.sin(0.35), 0.0, 0.0, math.cos(0.35))))
    np.testing.assert_allclose(t, [1.0, 0.0, 0.0], atol=1e-15)


@pytest.mark.parametrize("index", range(3))
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_position_rejected(index, bad):
    position = [0.1, 0.2, 0.3]
    position[index] = bad
    with pytest.raises(ValueError, match=r"goal position must be finite, got (nan|inf|-inf) at index \(%d,\)" % index):
        goal_from_msg(_pose(position=position))
    with pytest.raises(ValueError, match="goal position must be finite"):
        goal_to_msg(position, [1, 0, 0])


@pytest.mark.parametrize("index", range(4))
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_orientation_rejected(index, bad):
    q = [0.0, 0.0, 0.0, 1.0]
    q[index] = bad
    with pytest.raises(ValueError, match=r"goal orientation quaternion \(x, y, z, w\) must be finite, got (nan|inf)"):
        goal_from_msg(_pose(q=q))


@pytest.mark.parametrize("q", [(0.0, 0.0, 0.0, 0.0), (1e-10, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, -5e-10)])
def test_zero_quaternion_rejected(q):
    with pytest.raises(ValueError, match=r"goal orientation quaternion .* has norm .* < 1e-09"):
        goal_from_msg(_pose(q=q))


def test_tiny_but_valid_quaternion_accepted():
    _, t = goal_from_msg(_pose(q=(0.0, 0.0, 0.0, 1e-6)))
    np.testing.assert_allclose(t, [1.0, 0.0, 0.0])


@pytest.mark.parametrize("frame", ["map", "", "World", "base_link"])
def test_wrong_frame_rejected(frame):
    with pytest.raises(ValueError, match=r"goal frame_id must be 'world', got %r" % frame):
        goal_from_msg(_pose(frame=frame))


def test_expected_frame_none_skips_the_check():
    p, _ = goal_from_msg(_pose(frame="map"), expected_frame=None)
    np.testing.assert_array_equal(p, [0.1, 0.2, 0.3])


@pytest.mark.parametrize("tangent", [[0, 0, 0], [1e-10, 0, 0], [math.nan, 1, 0], [math.inf, 0, 0]])
def test_bad_tangent_rejected(tangent):
    with pytest.raises(ValueError, match=r"goal tangent (must have a direction, got norm|must be finite, got)"):
        goal_to_msg([0, 0, 0], tangent)


@pytest.mark.parametrize("position", [[0, 0], [0, 0, 0, 0], "abc", [[0, 0, 0]]])
def test_bad_position_shape_rejected(position):
    with pytest.raises(ValueError, match="goal position must"):
        goal_to_msg(position, [1, 0, 0])


def test_decoded_arrays_are_read_only():
    p, t = goal_from_msg(goal_to_msg([1, 2, 3], [0, 0, 1]))
    with pytest.raises(ValueError):
        p[0] = 5.0
    with pytest.raises(ValueError):
        t[0] = 5.0


def test_goal_id_is_the_stamp_in_ns():
    assert goal_id_from_msg(goal_to_msg([0, 0, 0], [1, 0, 0], stamp_ns=12_000_000_345)) == "12000000345"
