"""TF of the snake: ``tf2_msgs/TFMessage`` of the link frames, as robot_state_publisher sends them.

The tree follows the URDF (``snake_head_sim.core.urdf``: link ``link_i``'s frame is the core's link
frame, joint ``joint_i`` at x = l_i in ``link_i``'s frame, rotating about its robot.yaml axis):
``world`` → ``link_1`` is the measured pose of the base, and each ``link_i`` → ``link_{i+1}`` is
the joint's fixed offset followed by its rotation by the measured angle. Every transform of one
message carries the stamp of the joint state it was computed from. Nothing in the tree is fixed
(the base moves, every joint turns), so nothing goes to ``/tf_static``.

Several robots share one ``/tf``: each names its links with a frame prefix (``robot1/link_1``,
as robot_state_publisher's ``frame_prefix`` does; :mod:`snake_head_planner.model.frames`), under
the one ``world``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Quaternion, Transform, TransformStamped, Vector3
from std_msgs.msg import Header
from tf2_msgs.msg import TFMessage

from .robot_markers import quaternions_from_matrices
from .topics import WORLD_FRAME


def _time(stamp_ns: int) -> Time:
    stamp_ns = max(int(stamp_ns), 0)
    return Time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)


def _transform(parent: str, child: str, stamp: Time, xyz, quat_xyzw) -> TransformStamped:
    x, y, z, w = (float(v) for v in quat_xyzw)
    return TransformStamped(
        header=Header(stamp=stamp, frame_id=parent), child_frame_id=child,
        transform=Transform(translation=Vector3(x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2])),
                            rotation=Quaternion(x=x, y=y, z=z, w=w)))


def unit_axes(axes: np.ndarray) -> np.ndarray:
    """(J, 3) ``axes`` scaled to unit length (those :func:`joint_quaternions` rotates about)."""
    axes = np.asarray(axes, dtype=float)
    return axes / np.linalg.norm(axes, axis=1, keepdims=True)


def axis_quaternions(units: np.ndarray, q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """(J, 4) unit quaternions (x, y, z, w) of rotations by ``q`` (J,) rad about the unit vectors
    ``units`` (J, 3), written into ``out`` (J, 4) when given."""
    half = 0.5 * np.asarray(q, dtype=float)
    out = np.empty((units.shape[0], 4)) if out is None else out
    out[:, :3] = units * np.sin(half)[:, None]
    out[:, 3] = np.cos(half)
    return out


def joint_quaternions(axes: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(J, 4) unit quaternions (x, y, z, w) of rotations by ``q`` (J,) rad about ``axes`` (J, 3)."""
    return axis_quaternions(unit_axes(axes), q)


def _checked(n_joints: int, q: np.ndarray, base_frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    q = np.asarray(q, dtype=float)
    if q.shape != (n_joints,) or not np.all(np.isfinite(q)):
        raise ValueError(f"expected {n_joints} finite joint angles, got {q.tolist()}")
    base = np.asarray(base_frame, dtype=float)
    if base.shape != (4, 4) or not np.all(np.isfinite(base)):
        raise ValueError("base frame must be a finite (4, 4) transform")
    return q, base


def snake_tf(link_names: Sequence[str], link_lengths: np.ndarray, joint_axes: np.ndarray, q: np.ndarray,
             base_frame: np.ndarray, stamp_ns: int, world_frame: str = WORLD_FRAME) -> TFMessage:
    """The tree at one joint state: ``world_frame`` → link_1 from ``base_frame`` (4, 4), then
    link_i → link_{i+1} from joint angles ``q`` (J,) rad, J = len(link_names) - 1."""
    q, base = _checked(len(link_names) - 1, q, base_frame)
    stamp = _time(stamp_ns)
    out = [_transform(world_frame, link_names[0], stamp, base[:3, 3], quaternions_from_matrices(base[:3, :3]))]
    for i, quat in enumerate(joint_quaternions(joint_axes, q)):
        out.append(_transform(link_names[i], link_names[i + 1], stamp, (link_lengths[i], 0.0, 0.0), quat))
    return TFMessage(transforms=out)


def transforms_from_msg(msg: TFMessage) -> dict[tuple[str, str], np.ndarray]:
    """(parent, child) -> (4, 4) transform of every entry of a TFMessage."""
    out = {}
    for t in msg.transforms:
        r, p = t.transform.rotation, t.transform.translation
        x, y, z, w = r.x, r.y, r.z, r.w
        m = np.eye(4)
        m[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
        m[:3, 3] = (p.x, p.y, p.z)
        out[(t.header.frame_id, t.child_frame_id)] = m
    return out
