"""Parameter descriptors and plan-marker codec of snake_head_msgs_py."""

from __future__ import annotations

import numpy as np
import pytest
from rcl_interfaces.msg import ParameterType
from visualization_msgs.msg import Marker

from snake_head_msgs_py import parameter_descriptor, plan_markers_from_msg, plan_markers_to_msg
from snake_head_planner.model.param_spec import ParamSpec


def test_descriptor_range_follows_the_declared_type():
    d = parameter_descriptor(ParamSpec("window", 3, "fitted together", "links", 1, 9))
    assert d.name == "window" and d.description == "links, fitted together" and d.read_only
    assert d.type == ParameterType.PARAMETER_INTEGER
    assert [(r.from_value, r.to_value, r.step) for r in d.integer_range] == [(1, 9, 1)]
    assert not d.floating_point_range
    f = parameter_descriptor(ParamSpec("k", 0.5, "root pick", "m", 0.0, 2.0, read_only=False))
    assert [(r.from_value, r.to_value) for r in f.floating_point_range] == [(0.0, 2.0)]
    assert not f.integer_range and not f.read_only and f.type == ParameterType.PARAMETER_DOUBLE


def test_descriptor_without_bounds_and_for_arrays_and_bools():
    d = parameter_descriptor(ParamSpec("gui", True, "flag"))
    assert d.type == ParameterType.PARAMETER_BOOL and not d.integer_range and not d.floating_point_range
    assert parameter_descriptor(ParamSpec("q0", (), "rad", type="double_array")).type == \
        ParameterType.PARAMETER_DOUBLE_ARRAY
    assert parameter_descriptor(ParamSpec("topics", ("/a",), "topics")).type == ParameterType.PARAMETER_STRING_ARRAY


def test_float_bounds_written_as_whole_numbers_are_not_truncated():
    d = parameter_descriptor(ParamSpec("joint_velocity_limit", 1.0, "every joint", "rad/s", 1e-3, 20))
    assert [(r.from_value, r.to_value) for r in d.floating_point_range] == [(1e-3, 20.0)]


@pytest.mark.parametrize("default, bounds, kind, words", [
    (True, (0, 1), "", "need a number"), ("fast", (0.0, 1.0), "", "need a number"),
    ((0.5,), (0.0, 1.0), "", "need a number"), (2, (1.5, 9.5), "", "whole-number bounds"),
    (1, (), "double", "must be a number"), (3.0, (0.0, 1.0), "", "outside"), ((), (), "", "give the type"),
    (1.0, (), "float", "type must be one of"), (0.5, (0.0, None), "", "both bounds"), (0.5, (2.0, 1.0), "", "above"),
])
def test_a_declaration_that_cannot_hold_is_refused(default, bounds, kind, words):
    with pytest.raises(ValueError, match=f"^parameter p: .*{words}"):
        ParamSpec("p", default, "x", "", *bounds, type=kind)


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
