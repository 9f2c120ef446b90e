"""Obstacle codec: MarkerArray of SPHERE markers ↔ spheres, ADD / DELETE / DELETEALL."""

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Pose, Quaternion, Vector3
from hypothesis import given, strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from snake_head_msgs_py import (
    Sphere,
    apply_obstacle_markers,
    delete_sphere_marker,
    marker_array_delete_all,
    spheres_from_marker_array,
    spheres_to_marker_array,
)
from snake_head_msgs_py.obstacles import OBSTACLE_NAMESPACE, OBSTACLE_RGBA

coords = st.floats(-5.0, 5.0, allow_nan=False)
spheres = st.builds(
    Sphere,
    id=st.integers(-(2**31), 2**31 - 1),
    centre=st.tuples(coords, coords, coords),
    radius=st.floats(1e-4, 2.0),
)
sphere_lists = st.lists(spheres, max_size=8, unique_by=lambda s: s.id)


def _marker(mid, action=Marker.ADD, mtype=Marker.SPHERE, scale=(0.2, 0.2, 0.2), centre=(0.0, 0.0, 0.0), frame="world"):
    return Marker(
        header=Header(frame_id=frame),
        id=mid,
        type=mtype,
        action=action,
        pose=Pose(position=Point(x=centre[0], y=centre[1], z=centre[2])),
        scale=Vector3(x=scale[0], y=scale[1], z=scale[2]),
    )


def test_spheres_to_marker_array_builds_the_expected_message():
    msg = spheres_to_marker_array([Sphere(3, np.array([0.1, 0.2, 0.3]), 0.05)], stamp_ns=2_000_000_001)
    r, g, b, a = OBSTACLE_RGBA
    expected = MarkerArray(
        markers=[
            Marker(
                header=Header(stamp=Time(sec=2, nanosec=1), frame_id="world"),
                ns=OBSTACLE_NAMESPACE,
                id=3,
                type=Marker.SPHERE,
                action=Marker.ADD,
                pose=Pose(position=Point(x=0.1, y=0.2, z=0.3), orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)),
                scale=Vector3(x=0.1, y=0.1, z=0.1),
                color=ColorRGBA(r=r, g=g, b=b, a=a),
            )
        ]
    )
    assert msg == expected


@given(sphere_lists)
def test_round_trip(items):
    msg = spheres_to_marker_array(items)
    assert spheres_from_marker_array(msg) == sorted(items, key=lambda s: s.id)
    assert apply_obstacle_markers({}, msg) == {s.id: s for s in items}
    assert deserialize_message(serialize_message(msg), MarkerArray) == msg


@given(sphere_lists, sphere_lists)
def test_replace_all_yields_exactly_the_new_set(old, new):
    current = apply_obstacle_markers({}, spheres_to_marker_array(old))
    assert apply_obstacle_markers(current, spheres_to_marker_array(new, replace_all=True)) == {s.id: s for s in new}


def test_add_move_delete_deleteall_in_order():
    a = Sphere(1, np.array([0.0, 0.0, 0.1]), 0.1)
    b = Sphere(2, np.array([1.0, 0.0, 0.1]), 0.2)
    current = apply_obstacle_markers({}, spheres_to_marker_array([a, b]))
    assert current == {1: a, 2: b}
    moved = Sphere(1, np.array([0.5, 0.5, 0.5]), 0.3)
    current = apply_obstacle_markers(current, spheres_to_marker_array([moved]))
    assert current == {1: moved, 2: b}
    current = apply_obstacle_markers(current, MarkerArray(markers=[delete_sphere_marker(2)]))
    assert current == {1: moved}
    # Absent ids are ignored on DELETE.
    assert apply_obstacle_markers(current, MarkerArray(markers=[delete_sphere_marker(99)])) == {1: moved}
    assert apply_obstacle_markers(current, marker_array_delete_all()) == {}
    # Order matters inside one array: DELETEALL then ADD keeps the ADD, ADD then DELETEALL does not.
    add_b = spheres_to_marker_array([b]).markers
    clear = marker_array_delete_all().markers
    assert apply_obstacle_markers(current, MarkerArray(markers=clear + add_b)) == {2: b}
    assert apply_obstacle_markers(current, MarkerArray(markers=add_b + clear)) == {}


def test_input_dict_is_not_mutated_even_on_error():
    a = Sphere(1, np.array([0.0, 0.0, 0.1]), 0.1)
    current = {1: a}
    apply_obstacle_markers(current, marker_array_delete_all())
    assert current == {1: a}
    bad = MarkerArray(markers=[delete_sphere_marker(1), _marker(5, mtype=Marker.CUBE)])
    with pytest.raises(ValueError):
        apply_obstacle_markers(current, bad)
    assert current == {1: a}


def test_delete_markers_with_empty_frame_accepted():
    a = Sphere(1, np.array([0.0, 0.0, 0.1]), 0.1)
    deletion = Marker(id=1, action=Marker.DELETE)
    assert apply_obstacle_markers({1: a}, MarkerArray(markers=[deletion])) == {}
    assert apply_obstacle_markers({1: a}, MarkerArray(markers=[Marker(action=Marker.DELETEALL)])) == {}


def test_scale_to_radius_and_centre():
    (s,) = spheres_from_marker_array(MarkerArray(markers=[_marker(7, scale=(0.5, 0.5, 0.5), centre=(1, 2, 3))]))
    assert s.id == 7 and s.radius == 0.25
    np.testing.assert_array_equal(s.centre, [1.0, 2.0, 3.0])


@pytest.mark.parametrize("mtype", [Marker.CUBE, Marker.CYLINDER, Marker.ARROW, Marker.SPHERE_LIST])
def test_non_sphere_rejected(mtype):
    with pytest.raises(ValueError, match=r"obstacle marker id 42 must be of type SPHERE \(2\), got type %d" % mtype):
        apply_obstacle_markers({}, MarkerArray(markers=[_marker(42, mtype=mtype)]))


@pytest.mark.parametrize(
    "scale", [(0.0, 0.0, 0.0), (-0.2, -0.2, -0.2), (math.nan, math.nan, math.nan), (math.inf,) * 3, (0.2, 0.0, 0.2)]
)
def test_bad_diameter_rejected(scale):
    with pytest.raises(ValueError, match=r"obstacle marker id 8 must have a finite positive diameter, got scale"):
        apply_obstacle_markers({}, MarkerArray(markers=[_marker(8, scale=scale)]))


@pytest.mark.parametrize("scale", [(0.2, 0.3, 0.2), (0.2, 0.2, 0.1), (0.4, 0.2, 0.2)])
def test_non_uniform_scale_rejected(scale):
    with pytest.raises(ValueError, match=r"obstacle marker id 9 must have a uniform scale .* got scale \(0\.[0-9]"):
        apply_obstacle_markers({}, MarkerArray(markers=[_marker(9, scale=scale)]))


def test_float_noise_in_scale_accepted():
    (s,) = spheres_from_marker_array(MarkerArray(markers=[_marker(9, scale=(0.3, 0.3 * (1 + 1e-12), 0.3))]))
    assert s.radius == 0.15


@pytest.mark.parametrize("frame", ["map", ""])
def test_wrong_frame_on_add_rejected(frame):
    with pytest.raises(ValueError, match=r"obstacle marker id 4 frame_id must be 'world', got %r" % frame):
        apply_obstacle_markers({}, MarkerArray(markers=[_marker(4, frame=frame)]))


def test_wrong_frame_on_delete_rejected():
    with pytest.raises(ValueError, match=r"obstacle marker id 4 frame_id must be 'world', got 'map'"):
        apply_obstacle_markers({}, MarkerArray(markers=[_marker(4, action=Marker.DELETE, frame="map")]))


def test_non_finite_centre_rejected():
    with pytest.raises(ValueError, match=r"obstacle marker id 6 centre must be finite, got nan"):
        apply_obstacle_markers({}, MarkerArray(markers=[_marker(6, centre=(0.0, math.nan, 0.0))]))


def test_unknown_action_rejected():
    with pytest.raises(ValueError, match=r"obstacle marker id 5 has unknown action 1"):
        apply_obstacle_markers({}, MarkerArray(markers=[_marker(5, action=1)]))


@pytest.mark.parametrize(
    "kwargs, pattern",
    [
        (dict(id=1, centre=[0, 0, 0], radius=0.0), r"sphere 1 radius must be > 0 m, got 0\.0"),
        (dict(id=1, centre=[0, 0, 0], radius=-1.0), r"sphere 1 radius must be > 0 m, got -1\.0"),
        (dict(id=1, centre=[0, 0, 0], radius=math.nan), r"sphere 1 radius must be finite, got nan"),
        (dict(id=1, centre=[0, 0], radius=0.1), r"sphere 1 centre must have shape \(3,\), got shape \(2,\)"),
        (dict(id=1, centre=[0, math.inf, 0], radius=0.1), r"sphere 1 centre must be finite, got inf"),
        (dict(id=1.5, centre=[0, 0, 0], radius=0.1), r"sphere id must be an integer, got 1\.5"),
        (dict(id=2**31, centre=[0, 0, 0], radius=0.1), r"sphere id must be in .* got 2147483648"),
    ],
)
def test_bad_sphere_rejected(kwargs, pattern):
    with pytest.raises(ValueError, match=pattern):
        Sphere(**kwargs)


def test_duplicate_ids_rejected():
    s = Sphere(3, np.zeros(3), 0.1)
    with pytest.raises(ValueError, match="sphere ids must be unique, got id 3 twice"):
        spheres_to_marker_array([s, Sphere(3, np.ones(3), 0.2)])


def test_sphere_is_frozen_and_its_centre_read_only():
    s = Sphere(1, [0.0, 0.0, 0.0], 0.1)
    with pytest.raises(AttributeError):
        s.radius = 0.2  # type: ignore[misc]
    with pytest.raises(ValueError):
        s.centre[0] = 1.0
    assert s != Sphere(1, [0.0, 0.0, 0.0], 0.2)
    assert s != Sphere(1, [0.0, 0.0, 1e-9], 0.1)


def test_delete_helpers_build_the_expected_markers():
    assert delete_sphere_marker(4) == Marker(
        header=Header(frame_id="world"), ns=OBSTACLE_NAMESPACE, id=4, type=Marker.SPHERE, action=Marker.DELETE
    )
    assert marker_array_delete_all() == MarkerArray(
        markers=[Marker(header=Header(frame_id="world"), ns=OBSTACLE_NAMESPACE, action=Marker.DELETEALL)]
    )
