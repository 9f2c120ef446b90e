"""Small geometry messages for viewers: backbone ``Path``, ``PointStamped``, ``PolygonStamped``.

All coordinates in metres in the header's frame (``world`` by default).
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Point, Point32, PointStamped, Polygon, PolygonStamped, Pose, PoseStamped
from nav_msgs.msg import Path

from snake_head_msgs_py.shapes import FloatArray, Points, Vec3

from . import _checks
from .goal import (
    MIN_TANGENT_NORM,
    matrix_from_quaternion,
    quaternion_from_x_axis,
    quaternion_msg,
    unit_quaternion_from_msg,
)
from .robot_markers import quaternions_from_matrices
from .stamps import make_header
from .topics import WORLD_FRAME

_FLOAT32_MAX = float(np.finfo(np.float32).max)


def _path_tangents(points: Points) -> Points:
    """(N, 3) finite-difference tangents (unnormalised); zero where points repeat."""
    if points.shape[0] < 2:
        return np.tile([1.0, 0.0, 0.0], (points.shape[0], 1))
    tangents = np.gradient(points, axis=0)
    valid = np.linalg.norm(tangents, axis=1) >= MIN_TANGENT_NORM
    if not valid.any():
        return np.tile([1.0, 0.0, 0.0], (points.shape[0], 1))
    # A repeated point borrows the nearest valid tangent so every pose has an orientation.
    valid_index = np.flatnonzero(valid)
    nearest = valid_index[np.abs(np.arange(points.shape[0])[:, None] - valid_index[None, :]).argmin(axis=1)]
    return tangents[nearest]


def path_to_msg(
    points: object,
    stamp_ns: int = 0,
    frame_id: str = WORLD_FRAME,
    tangents: object | None = None,
) -> Path:
    """Encode a polyline (e.g. the backbone curve) as a ``nav_msgs/Path``.

    Args:
        points: (N, 3) metres, N ≥ 0.
        stamp_ns: stamp of the path and of every pose, ns.
        frame_id: frame of the path and of every pose.
        tangents: (N, 3) curve tangents (any non-zero length) for the pose orientations;
            None estimates them by finite differences (repeated points take the nearest
            valid tangent; a single point or a degenerate path points along +x).

    Each pose's orientation is the minimal rotation taking +x to its tangent.
    """
    pts = _checks.float_array(points, "path points", (None, 3))
    if tangents is None:
        tan = _path_tangents(pts)
    else:
        tan = _checks.float_array(tangents, "path tangents", (pts.shape[0], 3))
    header = make_header(stamp_ns, frame_id)
    poses = []
    for i, (p, t) in enumerate(zip(pts, tan)):
        if float(np.linalg.norm(t)) < MIN_TANGENT_NORM:
            raise ValueError(f"path tangent {i} must have a direction, got {t.tolist()}")
        pose = Pose(
            position=Point(x=float(p[0]), y=float(p[1]), z=float(p[2])),
            orientation=quaternion_msg(quaternion_from_x_axis(t)),
        )
        poses.append(PoseStamped(header=make_header(stamp_ns, frame_id), pose=pose))
    return Path(header=header, poses=poses)


def path_from_msg(msg: Path, expected_frame: str | None = WORLD_FRAME) -> Points:
    """Decode the (N, 3) pose positions of a ``Path``, metres.

    The path's frame must be ``expected_frame`` (no check when None); a pose's own
    frame_id must be empty or the path's. NaN/inf positions raise ``ValueError``.
    """
    _checks.frame(msg.header.frame_id, expected_frame, "path")
    for i, pose in enumerate(msg.poses):
        if pose.header.frame_id not in ("", msg.header.frame_id):
            raise ValueError(
                f"path pose {i} frame_id must be empty or {msg.header.frame_id!r}, got {pose.header.frame_id!r}"
            )
    xyz = [[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in msg.poses]
    return _checks.float_array(np.reshape(np.array(xyz, dtype=np.float64), (-1, 3)), "path points", (None, 3))


def point_stamped(xyz: object, stamp_ns: int = 0, frame_id: str = WORLD_FRAME) -> PointStamped:
    """Encode a (3,) point, metres (e.g. the ZMP at ground height)."""
    p = _checks.float_array(xyz, "point", (3,))
    point = Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))
    return PointStamped(header=make_header(stamp_ns, frame_id), point=point)


def point_from_msg(msg: PointStamped, expected_frame: str | None = WORLD_FRAME) -> Vec3:
    """Decode a ``PointStamped`` into a (3,) array, metres."""
    _checks.frame(msg.header.frame_id, expected_frame, "point")
    return _checks.float_array([msg.point.x, msg.point.y, msg.point.z], "point", (3,))


def polygon_stamped(
    vertices: object, stamp_ns: int = 0, frame_id: str = WORLD_FRAME, z: float = 0.0
) -> PolygonStamped:
    """Encode (K, 2) or (K, 3) vertices, metres; 2-D vertices are placed at height ``z`` (m).

    ``geometry_msgs/Point32`` is float32: coordinates are rounded to ~1e-7 relative.
    """
    raw = np.asarray(vertices, dtype=object)
    if raw.size == 0:
        verts = np.zeros((0, 3))
    else:
        width = np.shape(raw)[-1] if raw.ndim == 2 else None
        if width not in (2, 3):
            raise ValueError(f"polygon vertices must have shape (K, 2) or (K, 3), got shape {np.shape(raw)}")
        verts = _checks.float_array(vertices, "polygon vertices", (None, width))
        if width == 2:
            height = _checks.finite_float(z, "polygon z")
            verts = np.column_stack([verts, np.full(verts.shape[0], height)])
    magnitude = float(np.abs(verts).max()) if verts.size else 0.0
    if magnitude > _FLOAT32_MAX:
        raise ValueError(f"polygon vertices must fit float32, got magnitude {magnitude!r}")
    points = [Point32(x=float(v[0]), y=float(v[1]), z=float(v[2])) for v in verts]
    return PolygonStamped(header=make_header(stamp_ns, frame_id), polygon=Polygon(points=points))


def polygon_from_msg(msg: PolygonStamped, expected_frame: str | None = WORLD_FRAME) -> FloatArray:
    """Decode a ``PolygonStamped`` into (K, 3) vertices, metres (float32 precision)."""
    _checks.frame(msg.header.frame_id, expected_frame, "polygon")
    xyz = np.array([[p.x, p.y, p.z] for p in msg.polygon.points], dtype=np.float64).reshape(-1, 3)
    return _checks.float_array(xyz, "polygon vertices", (None, 3))


def base_pose_to_msg(frame: object, stamp_ns: int = 0, frame_id: str = WORLD_FRAME) -> PoseStamped:
    """Encode the measured pose of link_1's frame (``/snake_head/base_pose``): a (4, 4)
    homogeneous transform, metres, in ``frame_id``."""
    f = _checks.float_array(frame, "base frame", (4, 4))
    q = quaternions_from_matrices(f[:3, :3])
    pose = Pose(position=Point(x=float(f[0, 3]), y=float(f[1, 3]), z=float(f[2, 3])), orientation=quaternion_msg(q))
    return PoseStamped(header=make_header(stamp_ns, frame_id), pose=pose)


def base_pose_from_msg(msg: PoseStamped, expected_frame: str | None = WORLD_FRAME) -> FloatArray:
    """Decode ``/snake_head/base_pose`` into a (4, 4) transform (a non-unit quaternion is
    normalised). Raises ``ValueError`` for another frame, NaN/inf or a zero quaternion."""
    _checks.frame(msg.header.frame_id, expected_frame, "base pose")
    p = msg.pose.position
    frame = np.eye(4)
    frame[:3, 3] = _checks.float_array([p.x, p.y, p.z], "base position", (3,))
    frame[:3, :3] = matrix_from_quaternion(unit_quaternion_from_msg(msg.pose.orientation, "base orientation"))
    return frame
