"""Time stamps, clock and the small geometry helpers (Path, PointStamped, PolygonStamped)."""

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, Point32, PointStamped, Polygon, PolygonStamped, Pose, PoseStamped
from hypothesis import given, strategies as st
from hypothesis.extra import numpy as hnp
from nav_msgs.msg import Path
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Header

from snake_head_msgs_py import (
    clock_msg,
    duration_from_ns,
    ns_from_duration,
    ns_from_time,
    path_from_msg,
    path_to_msg,
    point_from_msg,
    point_stamped,
    polygon_from_msg,
    polygon_stamped,
    time_from_ns,
)
from snake_head_msgs_py.goal import x_axis_from_quaternion
from snake_head_msgs_py.stamps import MAX_STAMP_NS, MIN_DURATION_NS

coord = st.floats(-5.0, 5.0, allow_nan=False)


# ---- stamps -----------------------------------------------------------------------------


def test_time_from_ns_splits_seconds():
    assert time_from_ns(1_700_000_000_123_456_789) == Time(sec=1_700_000_000, nanosec=123_456_789)
    assert time_from_ns(0) == Time(sec=0, nanosec=0)
    assert time_from_ns(MAX_STAMP_NS) == Time(sec=2**31 - 1, nanosec=999_999_999)


@given(st.integers(0, MAX_STAMP_NS))
def test_time_round_trip(ns):
    assert ns_from_time(time_from_ns(ns)) == ns
    assert clock_msg(ns) == Clock(clock=time_from_ns(ns))


@given(st.integers(MIN_DURATION_NS, MAX_STAMP_NS))
def test_duration_round_trip(ns):
    d = duration_from_ns(ns)
    assert 0 <= d.nanosec < 1_000_000_000
    assert ns_from_duration(d) == ns


def test_negative_duration_form():
    assert duration_from_ns(-1) == Duration(sec=-1, nanosec=999_999_999)


@pytest.mark.parametrize(
    "ns, pattern",
    [
        (-1, r"stamp_ns must be in \[0, \d+\], got -1"),
        (MAX_STAMP_NS + 1, r"stamp_ns must be in .* got %d" % (MAX_STAMP_NS + 1)),
        (1.5, r"stamp_ns must be an integer, got 1\.5"),
        (True, r"stamp_ns must be an integer, got True"),
        ("5", r"stamp_ns must be an integer, got '5'"),
    ],
)
def test_bad_stamp_rejected(ns, pattern):
    with pytest.raises(ValueError, match=pattern):
        time_from_ns(ns)


def test_numpy_integer_stamp_accepted():
    assert time_from_ns(np.int64(3_000_000_001)) == Time(sec=3, nanosec=1)


@pytest.mark.parametrize("t", [Time(sec=-1, nanosec=0), Time(sec=0, nanosec=1_000_000_000)])
def test_bad_time_rejected(t):
    with pytest.raises(ValueError, match=r"time must have sec >= 0 and 0 <= nanosec < 1e9, got sec=%d nanosec=%d" % (t.sec, t.nanosec)):
        ns_from_time(t)


# ---- path -------------------------------------------------------------------------------


def test_path_to_msg_builds_the_expected_message():
    h = math.sqrt(0.5)
    header = Header(stamp=Time(sec=1, nanosec=0), frame_id="world")

    def pose(x, y, q):
        return PoseStamped(header=header, pose=Pose(position=Point(x=x, y=y, z=0.0), orientation=q))

    from geometry_msgs.msg import Quaternion

    expected = Path(
        header=header,
        poses=[
            pose(0.0, 0.0, Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)),
            pose(1.0, 0.0, Quaternion(x=0.0, y=0.0, z=math.sin(math.pi / 8), w=math.cos(math.pi / 8))),
            pose(1.0, 1.0, Quaternion(x=0.0, y=0.0, z=h, w=h)),
        ],
    )
    msg = path_to_msg([[0, 0, 0], [1, 0, 0], [1, 1, 0]], stamp_ns=1_000_000_000)
    assert msg.header == expected.header
    for got, want in zip(msg.poses, expected.poses):
        assert got.header == want.header and got.pose.position == want.pose.position
        o, w = got.pose.orientation, want.pose.orientation
        np.testing.assert_allclose([o.x, o.y, o.z, o.w], [w.x, w.y, w.z, w.w], atol=1e-15)


@given(hnp.arrays(np.float64, st.tuples(st.integers(0, 20), st.just(3)), elements=coord))
def test_path_round_trip_and_orientations_are_unit(points):
    msg = path_to_msg(points, stamp_ns=9)
    np.testing.assert_array_equal(path_from_msg(msg), points)
    for p in msg.poses:
        q = p.pose.orientation
        assert math.isclose(q.x**2 + q.y**2 + q.z**2 + q.w**2, 1.0, abs_tol=1e-12)
    assert deserialize_message(serialize_message(msg), Path) == msg


def test_path_orientation_follows_given_tangents():
    pts = np.array([[0, 0, 0], [0.1, 0, 0.1], [0.2, 0, 0.3]], dtype=float)
    tangents = np.array([[1, 0, 0], [0, 0, 1], [0, 1, 1]], dtype=float)
    msg = path_to_msg(pts, tangents=tangents)
    for p, t in zip(msg.poses, tangents):
        q = p.pose.orientation
        np.testing.assert_allclose(x_axis_from_quaternion([q.x, q.y, q.z, q.w]), t / np.linalg.norm(t), atol=1e-12)


def test_path_repeated_points_borrow_a_neighbour_tangent():
    msg = path_to_msg([[0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 1]])
    for p in msg.poses:
        q = p.pose.orientation
        np.testing.assert_allclose(x_axis_from_quaternion([q.x, q.y, q.z, q.w]), [0, 0, 1], atol=1e-12)


@pytest.mark.parametrize(
    "kwargs, pattern",
    [
        (dict(points=[[0, 0]]), r"path points must have shape \(N, 3\), got shape \(1, 2\)"),
        (dict(points=[[0, 0, math.nan]]), r"path points must be finite, got nan at index \(0, 2\)"),
        (dict(points=[[0, 0, 0], [1, 0, 0]], tangents=[[1, 0, 0]]), r"path tangents must have shape \(2, 3\)"),
        (dict(points=[[0, 0, 0], [1, 0, 0]], tangents=[[1, 0, 0], [0, 0, 0]]), r"path tangent 1 must have a direction"),
    ],
)
def test_bad_path_rejected(kwargs, pattern):
    with pytest.raises(ValueError, match=pattern):
        path_to_msg(**kwargs)


def test_path_from_msg_checks_frames():
    msg = path_to_msg([[0, 0, 0], [1, 0, 0]])
    msg.header.frame_id = "map"
    with pytest.raises(ValueError, match=r"path frame_id must be 'world', got 'map'"):
        path_from_msg(msg)
    msg = path_to_msg([[0, 0, 0], [1, 0, 0]])
    msg.poses[1].header.frame_id = "map"
    with pytest.raises(ValueError, match=r"path pose 1 frame_id must be empty or 'world', got 'map'"):
        path_from_msg(msg)
    msg.poses[1].header.frame_id = ""
    np.testing.assert_array_equal(path_from_msg(msg), [[0, 0, 0], [1, 0, 0]])


# ---- point / polygon --------------------------------------------------------------------


def test_point_stamped():
    msg = point_stamped([0.1, -0.2, -0.0215], stamp_ns=4)
    assert msg == PointStamped(header=Header(stamp=Time(sec=0, nanosec=4), frame_id="world"),
                               point=Point(x=0.1, y=-0.2, z=-0.0215))
    np.testing.assert_array_equal(point_from_msg(msg), [0.1, -0.2, -0.0215])
    with pytest.raises(ValueError, match=r"point must be finite, got inf"):
        point_stamped([0, math.inf, 0])
    with pytest.raises(ValueError, match=r"point must have shape \(3,\), got shape \(2,\)"):
        point_stamped([0, 0])
    msg.header.frame_id = "odom"
    with pytest.raises(ValueError, match=r"point frame_id must be 'world', got 'odom'"):
        point_from_msg(msg)


def test_polygon_stamped_2d_and_3d():
    msg = polygon_stamped([[0, 0], [1, 0], [0, 1]], z=-0.0215)
    assert msg == PolygonStamped(
        header=Header(frame_id="world"),
        polygon=Polygon(points=[Point32(x=0.0, y=0.0, z=-0.0215), Point32(x=1.0, y=0.0, z=-0.0215),
                                Point32(x=0.0, y=1.0, z=-0.0215)]),
    )
    np.testing.assert_array_equal(polygon_from_msg(msg)[:, :2], [[0, 0], [1, 0], [0, 1]])
    msg3 = polygon_stamped([[0, 0, 1], [1, 0, 2]])
    np.testing.assert_array_equal(polygon_from_msg(msg3), [[0, 0, 1], [1, 0, 2]])
    assert polygon_from_msg(polygon_stamped([])).shape == (0, 3)


@given(hnp.arrays(np.float64, st.tuples(st.integers(1, 10), st.just(2)), elements=coord))
def test_polygon_survives_the_wire_to_float32(vertices):
    wire = deserialize_message(serialize_message(polygon_stamped(vertices)), PolygonStamped)
    np.testing.assert_allclose(polygon_from_msg(wire)[:, :2], vertices, rtol=1e-7, atol=1e-7)


@pytest.mark.parametrize(
    "vertices, pattern",
    [
        ([[0, 0, 0, 0]], r"polygon vertices must have shape \(K, 2\) or \(K, 3\), got shape \(1, 4\)"),
        ([0, 0], r"polygon vertices must have shape \(K, 2\) or \(K, 3\), got shape \(2,\)"),
        ([[0, math.nan]], r"polygon vertices must be finite, got nan"),
        ([[0, 1e39]], r"polygon vertices must fit float32, got magnitude 1e\+39"),
    ],
)
def test_bad_polygon_rejected(vertices, pattern):
    with pytest.raises(ValueError, match=pattern):
        polygon_stamped(vertices)
