"""The planner's viewer markers (``/snake_head/plan_markers``): control points, backbone, links.

One ``MarkerArray`` per plan: a DELETEALL first (so a viewer drops the previous plan), then a
SPHERE_LIST of the Bézier control points and LINE_STRIPs of the backbone curve and the link
chain, each in its own namespace. Coordinates in metres in the header's frame.
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Point
from visualization_msgs.msg import Marker, MarkerArray

from . import _checks
from .obstacles import delete_all_marker
from .stamps import make_header
from .topics import WORLD_FRAME
from .types import Points

# namespace, marker type, line width / sphere diameter (m), colour (r, g, b)
PLAN_MARKER_SHAPES = (
    ("control_points", Marker.SPHERE_LIST, 0.02, (0.2, 0.4, 1.0)),
    ("backbone", Marker.LINE_STRIP, 0.006, (0.1, 0.8, 0.3)),
    ("links", Marker.LINE_STRIP, 0.012, (1.0, 0.6, 0.1)),
)


def plan_markers_to_msg(
    control_points: object, backbone: object, link_points: object, stamp_ns: int = 0, frame_id: str = WORLD_FRAME
) -> MarkerArray:
    """Encode a plan for viewers.

    Args:
        control_points: (N, 3) upper Bézier control points, metres.
        backbone: (M, 3) polyline of the whole backbone curve, metres.
        link_points: (18, 3) tail, joints and head tip (any K ≥ 2 points), metres.
    """
    arrays = (_checks.float_array(control_points, "control points", (None, 3)),
              _checks.float_array(backbone, "backbone points", (None, 3)),
              _checks.float_array(link_points, "link points", (None, 3)))
    markers = [delete_all_marker(stamp_ns, frame_id, "")]
    for i, ((ns, kind, width, (r, g, b)), points) in enumerate(zip(PLAN_MARKER_SHAPES, arrays)):
        m = Marker(header=make_header(stamp_ns, frame_id), ns=ns, id=i, type=kind, action=Marker.ADD)
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = m.scale.z = width
        m.color.r, m.color.g, m.color.b, m.color.a = r, g, b, 1.0
        m.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in points]
        markers.append(m)
    return MarkerArray(markers=markers)


def plan_markers_from_msg(msg: MarkerArray, expected_frame: str | None = WORLD_FRAME) -> dict[str, Points]:
    """Decode the point sets of a plan-markers message by namespace (``control_points``,
    ``backbone``, ``links``); a DELETEALL marker is skipped, a namespace missing raises."""
    out = {}
    for m in msg.markers:
        if m.action == Marker.DELETEALL:
            continue
        _checks.frame(m.header.frame_id, expected_frame, f"plan marker {m.ns!r}")
        xyz = np.array([(p.x, p.y, p.z) for p in m.points], dtype=float).reshape(-1, 3)
        out[m.ns] = _checks.float_array(xyz, f"plan marker {m.ns!r} points", (None, 3))
    missing = [ns for ns, *_ in PLAN_MARKER_SHAPES if ns not in out]
    if missing:
        raise ValueError(f"plan markers lack the namespace(s) {missing}")
    return out
