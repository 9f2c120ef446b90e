"""The planner's viewer markers (``/snake_head/plan_markers``): control points, backbone, links.

One ``MarkerArray`` per plan: a DELETEALL first (so a viewer drops the previous plan), then a
SPHERE_LIST of the Bézier control points and LINE_STRIPs of the backbone curve and the link
chain, each in its own namespace. Coordinates in metres in the header's frame.
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Point
from visualization_msgs.msg import Marker, MarkerArray

from snake_head_msgs_py.shapes import Points

from . import _checks
from .obstacles import delete_all_marker
from .stamps import make_header
from .topics import WORLD_FRAME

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
        control_points: (N, 3) upper Bézier control points, N ≥ 1, metres.
        backbone: (M, 3) polyline of the whole backbone curve, M ≥ 2, metres.
        link_points: (K, 3) tail, joints and head tip (18 for the snake), K ≥ 2, metres.
        stamp_ns: stamp of every marker, integer ns.
        frame_id: frame of every marker (``world``).
    """
    arrays = (_checks.float_array(control_points, "control points", (None, 3)),
              _checks.float_array(backbone, "backbone points", (None, 3)),
              _checks.float_array(link_points, "link points", (None, 3)))
    for (ns, kind, *_), points in zip(PLAN_MARKER_SHAPES, arrays):
        least = 2 if kind == Marker.LINE_STRIP else 1
        if points.shape[0] < least:
            raise ValueError(f"plan marker {ns!r} needs at least {least} points, got {points.shape[0]}")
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
    """Decode the (N, 3) point sets of a plan-markers message by namespace (``control_points``,
    ``backbone``, ``links``), metres. DELETEALL markers are skipped; a namespace missing,
    repeated, of the wrong marker type or in another frame than ``expected_frame`` (no check
    when None) raises ValueError."""
    kinds = {ns: kind for ns, kind, *_ in PLAN_MARKER_SHAPES}
    out = {}
    for m in msg.markers:
        if m.action == Marker.DELETEALL:
            continue
        _checks.frame(m.header.frame_id, expected_frame, f"plan marker {m.ns!r}")
        if m.ns in out:
            raise ValueError(f"plan marker namespace {m.ns!r} appears twice")
        if m.ns in kinds and m.type != kinds[m.ns]:
            raise ValueError(f"plan marker {m.ns!r} has type {m.type}, expected {kinds[m.ns]}")
        xyz = np.array([(p.x, p.y, p.z) for p in m.points], dtype=float).reshape(-1, 3)
        out[m.ns] = _checks.float_array(xyz, f"plan marker {m.ns!r} points", (None, 3))
    missing = [ns for ns in kinds if ns not in out]
    if missing:
        raise ValueError(f"plan markers lack the namespace(s) {missing}")
    return out
