"""Stability codec: Float64MultiArray with labelled layout ↔ StabilityReport."""

import math

import numpy as np
import pytest
from hypothesis import given, strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

from snake_head_msgs_py import STABILITY_LABELS, StabilityReport, stability_from_msg, stability_to_msg
from snake_head_msgs_py.stamps import MAX_STAMP_NS

SQUARE = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]

coord = st.floats(-3.0, 3.0, allow_nan=False)
xy = st.tuples(coord, coord)


@st.composite
def ccw_polygons(draw, min_vertices):
    """Regular-ish convex polygons, counter-clockwise, with a varying vertex count."""
    k = draw(st.integers(min_vertices, 12))
    if k == 0:
        return np.zeros((0, 2))
    cx, cy = draw(xy)
    r = draw(st.floats(0.01, 1.0))
    angles = np.sort(draw(st.lists(st.floats(0.0, 2 * math.pi, exclude_max=True), min_size=k, max_size=k, unique=True)))
    return np.column_stack([cx + r * np.cos(angles), cy + r * np.sin(angles)])


@st.composite
def reports(draw):
    contact = draw(st.booleans())
    return StabilityReport(
        stamp_ns=draw(st.integers(0, MAX_STAMP_NS)),
        zmp=draw(xy),
        com=draw(xy),
        zmp_margin=draw(coord),
        com_margin=draw(coord),
        stable=draw(st.booleans()),
        support_polygon=draw(ccw_polygons(1)),
        cop=draw(xy) if contact else (math.nan, math.nan),
        cop_margin=draw(coord) if contact else math.nan,
        contact_polygon=draw(ccw_polygons(0)),
    )


def _report(**overrides):
    fields = dict(
        stamp_ns=3_000_000_004,
        zmp=[0.4, 0.5],
        com=[0.5, 0.5],
        zmp_margin=0.4,
        com_margin=0.5,
        stable=True,
        support_polygon=SQUARE,
        cop=[0.45, 0.5],
        cop_margin=0.2,
        contact_polygon=[[0.2, 0.2], [0.8, 0.2], [0.5, 0.9]],
    )
    fields.update(overrides)
    return StabilityReport(**fields)


def test_layout_labels_sizes_strides():
    msg = stability_to_msg(_report())
    labels = [d.label for d in msg.layout.dim]
    assert labels == list(STABILITY_LABELS) == [
        "stamp", "zmp", "com", "zmp_margin", "com_margin", "stable",
        "support_polygon", "cop", "cop_margin", "contact_polygon",
    ]
    sizes = [d.size for d in msg.layout.dim]
    assert sizes == [2, 2, 2, 1, 1, 1, 8, 2, 1, 6]
    assert [d.stride for d in msg.layout.dim] == [0, 2, 4, 6, 7, 8, 9, 17, 19, 20]
    assert msg.layout.data_offset == 0
    assert len(msg.data) == sum(sizes) == 26


def test_message_values_match_the_documented_layout():
    msg = stability_to_msg(_report())
    expected = Float64MultiArray(
        layout=MultiArrayLayout(
            dim=[
                MultiArrayDimension(label=label, size=size, stride=stride)
                for label, size, stride in zip(
                    STABILITY_LABELS, [2, 2, 2, 1, 1, 1, 8, 2, 1, 6], [0, 2, 4, 6, 7, 8, 9, 17, 19, 20]
                )
            ],
            data_offset=0,
        ),
        data=[3.0, 4.0, 0.4, 0.5, 0.5, 0.5, 0.4, 0.5, 1.0, 0, 0, 1, 0, 1, 1, 0, 1, 0.45, 0.5, 0.2,
              0.2, 0.2, 0.8, 0.2, 0.5, 0.9],
    )
    assert msg == expected


def test_generic_reader_finds_fields_by_label():
    msg = stability_to_msg(_report(zmp_margin=0.125))
    dims = {d.label: d for d in msg.layout.dim}
    d = dims["zmp_margin"]
    assert list(msg.data[d.stride : d.stride + d.size]) == [0.125]
    d = dims["support_polygon"]
    np.testing.assert_array_equal(np.reshape(msg.data[d.stride : d.stride + d.size], (-1, 2)), SQUARE)


@given(reports())
def test_round_trip(report):
    msg = stability_to_msg(report)
    back = stability_from_msg(msg)
    assert back == report
    assert back.support_polygon.shape == report.support_polygon.shape
    assert back.contact_polygon.shape == report.contact_polygon.shape
    wire = deserialize_message(serialize_message(msg), Float64MultiArray)
    assert stability_from_msg(wire) == report


def test_defaults_mean_no_contact():
    r = StabilityReport(0, [0, 0], [0, 0], 0.1, 0.1, True, SQUARE)
    assert np.isnan(r.cop).all() and math.isnan(r.cop_margin) and r.contact_polygon.shape == (0, 2)
    back = stability_from_msg(stability_to_msg(r))
    assert back == r


def test_equality_sees_differences():
    assert _report() != _report(stable=False)
    assert _report() != _report(support_polygon=SQUARE[:3])
    assert _report() != _report(stamp_ns=3_000_000_005)


def _malformed(mutate):
    msg = stability_to_msg(_report())
    mutate(msg)
    return msg


@pytest.mark.parametrize(
    "mutate, pattern",
    [
        (lambda m: setattr(m.layout, "data_offset", 1), r"data_offset must be 0, got 1"),
        (lambda m: setattr(m.layout.dim[1], "label", "zmpp"), r"labels must be .* got .*'zmpp'"),
        (lambda m: m.layout.dim.pop(), r"labels must be .* got"),
        (lambda m: setattr(m.layout, "dim", []), r"labels must be .* got \[\]"),
        (lambda m: setattr(m.layout.dim[1], "size", 3), r"dim 'zmp' must have size 2, got 3"),
        (lambda m: setattr(m.layout.dim[6], "size", 7), r"dim 'support_polygon' must have an even size .* got 7"),
        (lambda m: setattr(m.layout.dim[2], "stride", 5), r"dim 'com' must have stride \(offset\) 4, got 5"),
        (lambda m: setattr(m, "data", list(m.data) + [0.0]), r"data must hold 26 values for its layout, got 27"),
        (lambda m: setattr(m, "data", list(m.data)[:-1]), r"data must hold 26 values for its layout, got 25"),
        (lambda m: m.data.__setitem__(8, 0.5), r"'stable' must be 0\.0 or 1\.0, got 0\.5"),
        (lambda m: m.data.__setitem__(1, 0.5), r"stamp must be integral .* got \[3\.0, 0\.5\]"),
        (lambda m: m.data.__setitem__(0, -1.0), r"stamp must be integral .* got \[-1\.0, 4\.0\]"),
        (lambda m: m.data.__setitem__(1, 1e9), r"stamp must be integral .* got \[3\.0, 1000000000\.0\]"),
        (lambda m: m.data.__setitem__(2, math.nan), r"zmp must be finite, got nan"),
        (lambda m: m.data.__setitem__(6, math.inf), r"zmp_margin must be finite, got inf"),
        (lambda m: m.data.__setitem__(10, math.nan), r"support_polygon must be finite, got nan"),
        (lambda m: m.data.__setitem__(17, math.nan), r"cop and cop_margin must both be NaN"),
        (lambda m: m.data.__setitem__(19, math.nan), r"cop and cop_margin must both be NaN"),
        (lambda m: m.data.__setitem__(17, math.inf), r"cop must not be infinite, got inf"),
    ],
)
def test_malformed_message_rejected(mutate, pattern):
    with pytest.raises(ValueError, match=pattern):
        stability_from_msg(_malformed(mutate))


@pytest.mark.parametrize(
    "overrides, pattern",
    [
        (dict(zmp=[0.0]), r"zmp must have shape \(2,\), got shape \(1,\)"),
        (dict(com=[0.0, math.nan]), r"com must be finite, got nan"),
        (dict(stable=1), r"stable must be a bool, got 1"),
        (dict(support_polygon=[]), r"support_polygon must have at least 1 vertex, got 0"),
        (dict(support_polygon=SQUARE[::-1]), r"support_polygon must be counter-clockwise .* got signed area -1\.0"),
        (dict(contact_polygon=[[0, 0], [0, 1], [1, 0]]), r"contact_polygon must be counter-clockwise"),
        (dict(support_polygon=[[0, 0, 0]]), r"support_polygon must have shape \(N, 2\), got shape \(1, 3\)"),
        (dict(stamp_ns=-1), r"stamp_ns must be in .* got -1"),
        (dict(stamp_ns=1.0), r"stamp_ns must be an integer, got 1\.0"),
        (dict(cop_margin=math.nan),
         r"cop and cop_margin must both be NaN .* got cop \[0\.45, 0\.5\] and cop_margin nan"),
        (dict(cop=[math.nan, 0.5]), r"cop and cop_margin must both be NaN"),
    ],
)
def test_bad_report_rejected(overrides, pattern):
    with pytest.raises(ValueError, match=pattern):
        _report(**overrides)


def test_to_msg_rejects_other_objects():
    with pytest.raises(ValueError, match="report must be a StabilityReport, got"):
        stability_to_msg({"zmp": [0, 0]})  # type: ignore[arg-type]
