"""Parameter descriptors and plan-marker codec of snake_head_msgs_py."""

from __future__ import annotations

import numpy as np
import pytest
from rcl_interfaces.msg import ParameterType
from visualization_msgs.msg import Marker

from snake_head_msgs_py import parameter_default, parameter_descriptor, plan_markers_from_msg, plan_markers_to_msg
from snake_head_planner.config import ParamSpec


def test_descriptor_range_follows_the_default_type():
    spec = ParamSpec("window", "links", 1, 9)
    d = parameter_descriptor(spec, 3)
    assert d.name == "window" and d.description == "links" and d.read_only
    assert [(r.from_value, r.to_value, r.step) for r in d.integer_range] == [(1, 9, 1)]
    assert not d.floating_point_range
    f = parameter_descriptor(ParamSpec("k", "m", 0.0, 2.0, read_only=False), 0.5)
    assert [(r.from_value, r.to_value) for r in f.floating_point_range] == [(0.0, 2.0)]
    assert not f.integer_range and not f.read_only


def test_descriptor_without_bounds_and_for_lists_and_bools():
    assert not parameter_descriptor(ParamSpec("gui", "flag"), True).integer_range
    d = parameter_descriptor(ParamSpec("q0", "rad"), [0.0, 1.0])
    assert d.type == ParameterType.PARAMETER_DOUBLE_ARRAY
    assert not d.floating_point_range and not d.integer_range


def test_a_whole_number_for_a_float_parameter_is_a_float():
    spec = ParamSpec("joint_velocity_limit", "rad/s", 1e-3, 20.0)
    default = parameter_default(spec, 1)
    assert isinstance(default, float) and default == 1.0
    d = parameter_descriptor(spec, default)
    assert [(r.from_value, r.to_value) for r in d.floating_point_range] == [(1e-3, 20.0)]  # not truncated
    assert parameter_default(ParamSpec("window", "links", 1, 9), 3) == 3


@pytest.mark.parametrize("bounds, default", [((0, 1), True), ((0.0, 1.0), "fast"), ((0.0, 1.0), [0.5]),
                                             ((1, 9), 2.5)])
def test_bounds_on_a_value_they_cannot_bound_are_refused(bounds, default):
    spec = ParamSpec("p", "x", *bounds)
    with pytest.raises(ValueError, match="parameter p"):
        parameter_default(spec, default)
    with pytest.raises(ValueError, match="parameter p"):
        parameter_descriptor(spec, default)


@pytest.mark.parametrize("low, high", [(0.0, None), (None, 1.0), (2.0, 1.0)])
def test_param_spec_refuses_half_or_inverted_bounds(low, high):
    with pytest.raises(ValueError, match="bound"):
        ParamSpec("x", "y", low, high)


def _arrays():
    rng = np.random.default_rng(3)
    return rng.normal(size=(5, 3)), rng.normal(size=(40, 3)), rng.normal(size=(18, 3))


def test_plan_markers_round_trip():
    ctrl, curve, links = _arrays()
    msg = plan_markers_to_msg(ctrl, curve, links, stamp_ns=1_500_000_000)
    assert msg.markers[0].action == Marker.DELETEALL
    kinds = {m.ns: m.type for m in msg.markers[1:]}
    assert kinds == {"control_points": Marker.SPHERE_LIST, "backbone": Marker.LINE_STRIP, "links": Marker.LINE_STRIP}
    assert all(m.header.stamp.sec == 1 and m.header.stamp.nanosec == 500_000_000 for m in msg.markers)
    assert len({m.id for m in msg.markers[1:]}) == 3
    back = plan_markers_from_msg(msg)
    np.testing.assert_array_equal(back["control_points"], ctrl)
    np.testing.assert_array_equal(back["backbone"], curve)
    np.testing.assert_array_equal(back["links"], links)


def test_plan_markers_bad_input():
    ctrl, curve, links = _arrays()
    bad = links.copy()
    bad[4, 1] = np.nan
    with pytest.raises(ValueError, match="link points must be finite"):
        plan_markers_to_msg(ctrl, curve, bad)
    with pytest.raises(ValueError, match="shape"):
        plan_markers_to_msg(ctrl[:, :2], curve, links)
    msg = plan_markers_to_msg(ctrl, curve, links, frame_id="map")
    with pytest.raises(ValueError, match="frame"):
        plan_markers_from_msg(msg)
    assert plan_markers_from_msg(msg, expected_frame="map")["links"].shape == (18, 3)
    with pytest.raises(ValueError, match="at least 2 points"):
        plan_markers_to_msg(ctrl, curve[:1], links)
    twice = plan_markers_to_msg(ctrl, curve, links)
    twice.markers.append(twice.markers[-1])
    with pytest.raises(ValueError, match="twice"):
        plan_markers_from_msg(twice)
    wrong = plan_markers_to_msg(ctrl, curve, links)
    wrong.markers[2].type = Marker.POINTS
    with pytest.raises(ValueError, match="type"):
        plan_markers_from_msg(wrong)
    msg.markers = msg.markers[:2]
    with pytest.raises(ValueError, match="namespace"):
        plan_markers_from_msg(msg, expected_frame=None)
