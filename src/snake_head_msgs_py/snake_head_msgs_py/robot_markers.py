"""The robot for viewers without TF (``/snake_head/robot_markers``): ``visualization_msgs/MarkerArray``.

tf2 is not available on every machine this suite runs on, so the sim draws the robot itself: one
``CUBE`` marker per link box (namespace ``links``, id = link index 0..16), its pose the box
centre and orientation in the world frame, ``scale`` = (length, width, height) of the box in
metres; optionally the ZMP (``SPHERE``, namespace ``zmp``) and the support polygon (closed
``LINE_STRIP``, namespace ``support_polygon``) on the ground surface. The obstacles are on their
own topic (``/snake_head/obstacles``), so a viewer shows both.

Each array starts with a ``DELETEALL`` so a viewer drops stale markers (e.g. a ZMP that is no
longer sent). Link frames are the core's (``kinematics.link_frames``): origin at the tail end of
the link, x along it; the box centre sits at x = l/2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import Point, Pose, Quaternion as QuaternionMsg, Vector3
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from snake_head_msgs_py.shapes import FloatArray, Points

from . import _checks
from .obstacles import delete_all_marker
from .stamps import make_header
from .topics import WORLD_FRAME

LINKS_NS = "links"
ZMP_NS = "zmp"
SUPPORT_POLYGON_NS = "support_polygon"
LINK_RGBA = (0.6, 0.6, 0.65, 1.0)  # the URDF's material colour
BASE_LINK_RGBA = (0.35, 0.45, 0.6, 1.0)
ZMP_RGBA = (0.1, 0.7, 0.2, 1.0)
POLYGON_RGBA = (0.1, 0.3, 0.9, 1.0)
ZMP_DIAMETER = 0.02  # m, big enough to see next to 43 mm modules
POLYGON_LINE_WIDTH = 0.005  # m


def quaternions_from_matrices(rotations: FloatArray) -> FloatArray:
    """(..., 4) unit quaternions (x, y, z, w) of rotation matrices (..., 3, 3) (Shepperd's
    method: the largest of w, x, y, z is computed from the trace, so none is lost to round-off).

    One (3, 3) matrix takes :func:`quaternion_from_matrix`, the same steps in scalars (the sim
    sends one for the base pose and the TF root 100 times a second: ~15x faster than the
    batched path's array set-up); the batched path is its reference."""
    r = np.asarray(rotations, dtype=float)
    if r.shape == (3, 3):
        return quaternion_from_matrix(r)
    return _quaternions_batched(r)


def _quaternions_batched(r: FloatArray) -> FloatArray:
    m00, m11, m22 = r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]
    trace = m00 + m11 + m22
    # candidates 4w², 4x², 4y², 4z² (each up to a factor), pick the largest per matrix
    cand = np.stack((1.0 + trace, 1.0 + m00 - m11 - m22, 1.0 - m00 + m11 - m22, 1.0 - m00 - m11 + m22), axis=-1)
    k = np.argmax(cand, axis=-1)
    s = 2.0 * np.sqrt(np.maximum(np.take_along_axis(cand, k[..., None], axis=-1)[..., 0], 1e-300))
    q = np.empty(r.shape[:-2] + (4,))
    d21, d02, d10 = r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0], r[..., 1, 0] - r[..., 0, 1]
    s01, s02, s12 = r[..., 0, 1] + r[..., 1, 0], r[..., 0, 2] + r[..., 2, 0], r[..., 1, 2] + r[..., 2, 1]
    rows = {
        0: (d21 / s, d02 / s, d10 / s, 0.25 * s),
        1: (0.25 * s, s01 / s, s02 / s, d21 / s),
        2: (s01 / s, 0.25 * s, s12 / s, d02 / s),
        3: (s02 / s, s12 / s, 0.25 * s, d10 / s),
    }
    for case, values in rows.items():
        mask = k == case
        q[mask] = np.stack(values, axis=-1)[mask]
    q *= np.where(q[..., 3:4] < 0.0, -1.0, 1.0)  # w >= 0: one of the two equivalent signs
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quaternion_from_matrix(rotation: FloatArray) -> FloatArray:
    """(4,) unit quaternion (x, y, z, w) of one rotation matrix (3, 3): :func:`quaternions_from_matrices`
    in scalars (the same candidate chosen, ties to the first; w >= 0)."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = np.asarray(rotation, dtype=float).tolist()
    trace = m00 + m11 + m22
    cand = (1.0 + trace, 1.0 + m00 - m11 - m22, 1.0 - m00 + m11 - m22, 1.0 - m00 - m11 + m22)
    k = cand.index(max(cand))
    s = 2.0 * math.sqrt(max(cand[k], 1e-300))
    if k == 0:
        q = ((m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s, 0.25 * s)
    elif k == 1:
        q = (0.25 * s, (m01 + m10) / s, (m02 + m20) / s, (m21 - m12) / s)
    elif k == 2:
        q = ((m01 + m10) / s, 0.25 * s, (m12 + m21) / s, (m02 - m20) / s)
    else:
        q = ((m02 + m20) / s, (m12 + m21) / s, 0.25 * s, (m10 - m01) / s)
    sign = -1.0 if q[3] < 0.0 else 1.0
    norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return np.array(q) * (sign / norm)


def _colour(rgba: tuple[float, ...]) -> ColorRGBA:
    return ColorRGBA(r=float(rgba[0]), g=float(rgba[1]), b=float(rgba[2]), a=float(rgba[3]))


def robot_markers_to_msg(
    frames: object,
    link_lengths: object,
    section: tuple[float, float],
    stamp_ns: int = 0,
    frame_id: str = WORLD_FRAME,
    *,
    n_base_links: int = 0,
    zmp: object | None = None,
    support_polygon: object | None = None,
    ground_z: float = 0.0,
) -> MarkerArray:
    """Encode the robot's link boxes (and optionally ZMP and support polygon) for viewers.

    Args:
        frames: (L, 4, 4) world link frames (origin at the link's tail end, x along it), m.
        link_lengths: (L,) box lengths, m.
        section: (width along y, height along z) of every box, m.
        stamp_ns: stamp of every marker, ns (sim time).
        frame_id: frame of every marker (``world``).
        n_base_links: links 0..n_base_links-1 get the base colour.
        zmp: (2,) ZMP (x, y), m, drawn at ``ground_z``; None: not drawn.
        support_polygon: (K, 2) vertices, m, drawn closed at ``ground_z``; None or K = 0: not drawn.
        ground_z: height of the ground surface, m.
    """
    f = _checks.float_array(frames, "link frames", (None, 4, 4))
    lengths = _checks.float_array(link_lengths, "link lengths", (f.shape[0],))
    width, height = (_checks.finite_float(v, "link section") for v in section)
    header = make_header(stamp_ns, frame_id)
    centres = f[:, :3, 3] + f[:, :3, 0] * (0.5 * lengths)[:, None]
    quats = quaternions_from_matrices(f[:, :3, :3])
    markers = [delete_all_marker(stamp_ns, frame_id, "")]
    for i, (c, q, length) in enumerate(zip(centres, quats, lengths)):
        markers.append(Marker(
            header=header, ns=LINKS_NS, id=i, type=Marker.CUBE, action=Marker.ADD,
            pose=Pose(position=Point(x=float(c[0]), y=float(c[1]), z=float(c[2])),
                      orientation=QuaternionMsg(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))),
            scale=Vector3(x=float(length), y=width, z=height),
            color=_colour(BASE_LINK_RGBA if i < n_base_links else LINK_RGBA),
        ))
    if zmp is not None:
        x, y = _checks.float_array(zmp, "zmp", (2,))
        markers.append(Marker(
            header=header, ns=ZMP_NS, id=0, type=Marker.SPHERE, action=Marker.ADD,
            pose=Pose(position=Point(x=float(x), y=float(y), z=float(ground_z)), orientation=QuaternionMsg(w=1.0)),
            scale=Vector3(x=ZMP_DIAMETER, y=ZMP_DIAMETER, z=ZMP_DIAMETER), color=_colour(ZMP_RGBA),
        ))
    if support_polygon is not None:
        poly = _checks.float_array(np.asarray(support_polygon, dtype=float).reshape(-1, 2),
                                   "support polygon", (None, 2))
        if poly.shape[0] > 0:
            closed = np.vstack((poly, poly[:1]))
            m = Marker(header=header, ns=SUPPORT_POLYGON_NS, id=0, type=Marker.LINE_STRIP, action=Marker.ADD,
                       pose=Pose(orientation=QuaternionMsg(w=1.0)), scale=Vector3(x=POLYGON_LINE_WIDTH),
                       color=_colour(POLYGON_RGBA))
            m.points = [Point(x=float(p[0]), y=float(p[1]), z=float(ground_z)) for p in closed]
            markers.append(m)
    return MarkerArray(markers=markers)


@dataclass(frozen=True)
class RobotMarkers:
    """Decoded robot markers: link box ``centres`` (L, 3) m, ``quaternions`` (L, 4) (x, y, z, w),
    ``sizes`` (L, 3) m; ``zmp`` (3,) m or None; ``support_polygon`` (K + 1, 3) closed, or None."""

    centres: Points
    quaternions: FloatArray
    sizes: Points
    zmp: FloatArray | None
    support_polygon: Points | None


def robot_markers_from_msg(msg: MarkerArray, expected_frame: str | None = WORLD_FRAME) -> RobotMarkers:
    """Decode a robot-markers message (links ordered by id); ValueError for a malformed one:
    another frame than ``expected_frame`` (no check when None), a link that is not a CUBE,
    repeated or missing link ids."""
    links: dict[int, Marker] = {}
    zmp = polygon = None
    for m in msg.markers:
        if m.action == Marker.DELETEALL:
            continue
        _checks.frame(m.header.frame_id, expected_frame, f"robot marker {m.ns!r} id {m.id}")
        if m.ns == LINKS_NS:
            if m.type != Marker.CUBE:
                raise ValueError(f"robot link marker id {m.id} has type {m.type}, expected CUBE ({Marker.CUBE})")
            if m.id in links:
                raise ValueError(f"robot link marker id {m.id} appears twice")
            links[m.id] = m
        elif m.ns == ZMP_NS:
            zmp = np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z])
        elif m.ns == SUPPORT_POLYGON_NS:
            polygon = np.array([(p.x, p.y, p.z) for p in m.points], dtype=float).reshape(-1, 3)
    if sorted(links) != list(range(len(links))) or not links:
        raise ValueError(f"robot link markers must have ids 0..L-1, got {sorted(links)}")
    ordered = [links[i] for i in range(len(links))]
    return RobotMarkers(
        centres=np.array([(m.pose.position.x, m.pose.position.y, m.pose.position.z) for m in ordered]),
        quaternions=np.array([(m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z,
                               m.pose.orientation.w) for m in ordered]),
        sizes=np.array([(m.scale.x, m.scale.y, m.scale.z) for m in ordered]),
        zmp=zmp,
        support_polygon=polygon,
    )
