"""The head goal of SPEC §3: ``geometry_msgs/PoseStamped`` ↔ (end point, unit end tangent).

On the wire, ``pose.position`` is the head end point (tip of the head link, end of the
backbone curve) in metres in frame ``world``, and the x-axis of ``pose.orientation`` is
the desired unit end tangent ``r_a``. Roll about that axis carries no meaning: the
encoder writes the minimal rotation taking +x to the tangent (for exactly −x: a half
turn about +z), the decoder ignores it.
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Point, Pose, PoseStamped, Quaternion as QuaternionMsg

from snake_head_msgs_py.shapes import FloatArray, Quaternion, Vec3

from . import _checks
from .stamps import make_header, ns_from_time
from .topics import WORLD_FRAME

MIN_QUATERNION_NORM = 1e-9  # a quaternion shorter than this carries no orientation
MIN_TANGENT_NORM = 1e-9  # a tangent shorter than this (m or unitless) has no direction


def unit_vector(vector: object, name: str = "tangent") -> Vec3:
    """Return ``vector`` (3,) scaled to unit length; refuses non-finite or near-zero vectors."""
    v = _checks.float_array(vector, name, (3,))
    norm = _checks.stable_norm(v)
    if norm < MIN_TANGENT_NORM:
        raise ValueError(f"{name} must have a direction, got norm {norm!r} < {MIN_TANGENT_NORM}: {v.tolist()}")
    scaled = v / np.max(np.abs(v))  # max-scaling first: no overflow or underflow in the norm
    unit = scaled / np.linalg.norm(scaled)
    unit.setflags(write=False)
    return unit


def quaternion_from_x_axis(tangent: object) -> Quaternion:
    """Return the unit quaternion (x, y, z, w) of the minimal rotation taking +x to ``tangent``.

    ``tangent`` is any non-zero (3,) vector; it is normalised first. For a tangent of
    exactly −x the rotation is a half turn about +z.
    """
    tx, ty, tz = (float(c) for c in unit_vector(tangent))
    # q ∝ (0, −tz, ty, 1 + tx). Near −x both parts vanish: divide by m = max(|ty|, |tz|)
    # and write 1 + tx = (ty² + tz²)/(1 − tx), so nothing cancels, underflows or overflows.
    m = max(abs(ty), abs(tz))
    if tx >= 0.0:
        q = np.array([0.0, -tz, ty, 1.0 + tx])
    elif m == 0.0:
        return np.array([0.0, 0.0, 1.0, 0.0])
    else:
        a, b = ty / m, tz / m
        q = np.array([0.0, -b, a, m * (a * a + b * b) / (1.0 - tx)])
    return q / np.linalg.norm(q)


def matrix_from_quaternion(q: object) -> FloatArray:
    """(3, 3) rotation matrix of the unit quaternion ``q`` (x, y, z, w)."""
    x, y, z, w = (float(c) for c in _checks.float_array(q, "quaternion", (4,)))
    return np.array([
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
        [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
        [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
    ])


def x_axis_from_quaternion(q: object) -> Vec3:
    """Return the first column of the rotation matrix of the unit quaternion ``q`` (x, y, z, w)."""
    return matrix_from_quaternion(q)[:, 0]


def quaternion_msg(q: object) -> QuaternionMsg:
    """Return ``q`` (x, y, z, w) as a ``geometry_msgs/Quaternion``."""
    x, y, z, w = (float(c) for c in _checks.float_array(q, "quaternion", (4,)))
    return QuaternionMsg(x=x, y=y, z=z, w=w)


def unit_quaternion_from_msg(q: QuaternionMsg, name: str = "orientation") -> Quaternion:
    """Return ``q`` as a normalised (x, y, z, w) array; refuses non-finite or zero quaternions."""
    raw = _checks.float_array([q.x, q.y, q.z, q.w], f"{name} quaternion (x, y, z, w)", (4,))
    norm = _checks.stable_norm(raw)
    if not norm >= MIN_QUATERNION_NORM:
        raise ValueError(
            f"{name} quaternion (x, y, z, w) = {tuple(raw.tolist())} has norm {norm!r} "
            f"< {MIN_QUATERNION_NORM}: it is not a rotation"
        )
    scaled = raw / np.max(np.abs(raw))
    return scaled / np.linalg.norm(scaled)


def goal_to_msg(
    position: object, tangent: object, stamp_ns: int = 0, frame_id: str = WORLD_FRAME
) -> PoseStamped:
    """Encode a head goal.

    Args:
        position: (3,) head end point, metres, in ``frame_id``.
        tangent: (3,) desired end tangent ``r_a`` in ``frame_id``; any non-zero length,
            it is normalised.
        stamp_ns: header stamp, integer nanoseconds.
        frame_id: frame of both vectors (SPEC: ``world``).

    Returns:
        A ``PoseStamped`` whose orientation's x-axis is the unit tangent.
    """
    p = _checks.float_array(position, "goal position", (3,))
    q = quaternion_from_x_axis(unit_vector(tangent, "goal tangent"))
    pose = Pose(position=Point(x=float(p[0]), y=float(p[1]), z=float(p[2])), orientation=quaternion_msg(q))
    return PoseStamped(header=make_header(stamp_ns, frame_id), pose=pose)


def goal_from_msg(msg: PoseStamped, expected_frame: str | None = WORLD_FRAME) -> tuple[Vec3, Vec3]:
    """Decode a head goal into ``(position (3,) m, unit tangent (3,))`` in ``expected_frame``.

    A non-unit quaternion is normalised. Raises ``ValueError`` for a frame other than
    ``expected_frame`` (no check when None), NaN/inf in position or orientation, and a
    quaternion of norm below ``MIN_QUATERNION_NORM``.
    """
    _checks.frame(msg.header.frame_id, expected_frame, "goal")
    position = _checks.float_array(
        [msg.pose.position.x, msg.pose.position.y, msg.pose.position.z], "goal position", (3,)
    )
    q = unit_quaternion_from_msg(msg.pose.orientation, "goal orientation")
    return position, unit_vector(x_axis_from_quaternion(q), "goal tangent")


def goal_id_from_msg(msg: PoseStamped) -> str:
    """Return the id that names a goal in its plan status: its header stamp in decimal ns.

    ``PoseStamped`` has no id field, so a sender that wants to match its status gives
    each goal a distinct stamp (e.g. the wall-clock time of sending).
    """
    return str(ns_from_time(msg.header.stamp))
