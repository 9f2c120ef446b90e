"""Joint trajectories on ``/snake_head/joint_trajectory``: ``trajectory_msgs/JointTrajectory`` ↔ arrays.

Positions in rad, velocities in rad/s, accelerations in rad/s², ``time_from_start`` as
exact integer nanoseconds (seconds given as floats are rounded to the nearest ns).
Every point carries the same fields: velocities and accelerations are either present
in all points or in none. Efforts are not used.
"""

from __future__ import annotations

import array
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from snake_head_msgs_py import _checks
from snake_head_msgs_py.joint_state import joint_order
from snake_head_msgs_py.raw import trajectory_arrays
from snake_head_msgs_py.shapes import FloatArray, IntArray, JointMatrix
from snake_head_msgs_py.stamps import (
    MAX_DURATION_NS,
    NS_PER_S,
    duration_from_ns,
    make_header,
)
from snake_head_msgs_py.topics import WORLD_FRAME


@dataclass(frozen=True, eq=False)
class JointTrajectoryData(_checks.ValueEqMixin):
    """A decoded joint trajectory; all arrays read-only.

    Attributes:
        joint_names: (J,) joint names, unique, in column order.
        times_ns: (N,) int64 time_from_start, ns (as sent; the receiver's gate checks them).
        positions: (N, J) rad.
        velocities: (N, J) rad/s, or None.
        accelerations: (N, J) rad/s², or None.
        stamp_ns: header stamp (start time; 0 = "now" by ROS convention), ns.
        frame_id: header frame_id.
    """

    joint_names: tuple[str, ...]
    times_ns: IntArray
    positions: JointMatrix
    velocities: JointMatrix | None
    accelerations: JointMatrix | None
    stamp_ns: int
    frame_id: str

    @property
    def times_s(self) -> FloatArray:
        """(N,) time_from_start, seconds."""
        return self.times_ns / NS_PER_S


def _times_ns(times_s: object) -> list[int]:
    times = _checks.float_array(times_s, "trajectory times_s", (None,))
    if times.shape[0] == 0:
        raise ValueError("trajectory must have at least one point, got 0 times")
    if times.min() < 0.0 or times.max() * NS_PER_S > MAX_DURATION_NS:
        limit = MAX_DURATION_NS / NS_PER_S
        raise ValueError(f"trajectory times_s must be in [0, {limit}] s, got {_checks.short_repr(times.tolist())}")
    return [round(float(t) * NS_PER_S) for t in times]


def _check_increasing(times_ns: Sequence[int]) -> None:
    for i in range(1, len(times_ns)):
        if times_ns[i] <= times_ns[i - 1]:
            raise ValueError(
                f"trajectory time_from_start must increase strictly, got {times_ns[i - 1]} ns "
                f"then {times_ns[i]} ns at point {i}"
            )


def joint_trajectory_to_msg(
    joint_names: Sequence[str],
    times_s: object,
    positions: object,
    velocities: object | None = None,
    accelerations: object | None = None,
    stamp_ns: int = 0,
    frame_id: str = WORLD_FRAME,
) -> JointTrajectory:
    """Build a ``JointTrajectory``.

    Args:
        joint_names: (J,) unique names.
        times_s: (N,) time_from_start of each point, s, ≥ 0, strictly increasing after
            rounding to integer ns.
        positions: (N, J) rad.
        velocities: (N, J) rad/s or None.
        accelerations: (N, J) rad/s² or None.
        stamp_ns: header stamp, ns (0: start on receipt).
        frame_id: header frame_id.

    Raises ``ValueError`` for no points, NaN/inf, inconsistent shapes, repeated names or
    times that do not increase strictly.
    """
    names = _checks.names_tuple(joint_names, "trajectory joint names")
    ns = _times_ns(times_s)
    _check_increasing(ns)
    shape = (len(ns), len(names))
    pos = _checks.float_array(positions, "trajectory positions", shape)
    vel = None if velocities is None else _checks.float_array(velocities, "trajectory velocities", shape)
    acc = None if accelerations is None else _checks.float_array(accelerations, "trajectory accelerations", shape)
    points = []
    for i, t in enumerate(ns):
        point = JointTrajectoryPoint(positions=pos[i].tolist(), time_from_start=duration_from_ns(t))
        if vel is not None:
            point.velocities = vel[i].tolist()
        if acc is not None:
            point.accelerations = acc[i].tolist()
        points.append(point)
    return JointTrajectory(header=make_header(stamp_ns, frame_id), joint_names=list(names), points=points)


def _rows(rows, shape: tuple[int, int]) -> np.ndarray:
    """(N, J) float64 array (a view, which the checks copy) of N rows of J values each (checked by
    the caller): an (N, J) array as it is; rclpy holds a float64[] field as an
    ``array.array('d')``, whose bytes are joined in one go (a list per row took 30 ms for 12,000
    points, this 4 ms)."""
    if isinstance(rows, np.ndarray):
        return rows.reshape(shape)
    if all(isinstance(r, array.array) and r.typecode == "d" for r in rows):
        return np.frombuffer(b"".join(r.tobytes() for r in rows), dtype=np.float64).reshape(shape)
    return np.array([list(r) for r in rows], dtype=float).reshape(shape)


def _optional_matrix(rows, name: str, shape: tuple[int, int]) -> JointMatrix | None:
    lengths = set(_lengths(rows))
    if lengths == {0}:
        return None
    if lengths != {shape[1]}:
        raise ValueError(
            f"trajectory {name} must be empty in every point or hold {shape[1]} values in every point, "
            f"got lengths {sorted(lengths)}"
        )
    return _checks.float_array(_rows(rows, shape), f"trajectory {name}", shape)


def joint_trajectory_from_msg(
    msg: JointTrajectory, expected_names: Sequence[str] | None = None
) -> JointTrajectoryData:
    """Decode a ``JointTrajectory`` into arrays (only decode: whether the robot may run it —
    times, limits, rates — is the receiver's one gate, ``snake_head_planner.motion.reference.validate_points``).

    With ``expected_names`` the columns are reordered to that order (unknown or missing
    names raise). Raises ``ValueError`` for what has no array form: no points, repeated
    names, points whose sizes disagree with the names, NaN/inf values.
    """
    times = np.array([(p.time_from_start.sec, p.time_from_start.nanosec) for p in msg.points],
                     dtype=np.int64).reshape(-1, 2)
    return _from_fields(msg.joint_names, times, [p.positions for p in msg.points],
                        [p.velocities for p in msg.points], [p.accelerations for p in msg.points],
                        (msg.header.stamp.sec, msg.header.stamp.nanosec), msg.header.frame_id, expected_names)


def joint_trajectory_from_cdr(data: bytes, expected_names: Sequence[str] | None = None) -> JointTrajectoryData:
    """:func:`joint_trajectory_from_msg` of a serialized ``JointTrajectory`` (a ``raw=True``
    subscription's bytes) read straight into arrays (:func:`snake_head_msgs_py.raw.trajectory_arrays`):
    the same result and the same refusals without building the message."""
    raw = trajectory_arrays(data)
    return _from_fields(raw.joint_names, raw.times, raw.positions, raw.velocities, raw.accelerations,
                        raw.stamp, raw.frame_id, expected_names)


def _from_fields(names: Sequence[str], times: np.ndarray, positions, velocities, accelerations,
                 stamp: tuple[int, int], frame_id: str, expected_names: Sequence[str] | None) -> JointTrajectoryData:
    """The checks and arrays of a trajectory given as its fields: ``times`` (N, 2) (sec, nanosec);
    each of ``positions``/``velocities``/``accelerations`` an (N, k) array or N rows."""
    order = joint_order(names, expected_names, "trajectory")
    if len(times) == 0:
        raise ValueError("trajectory must have at least one point, got 0")
    n_joints = len(names)
    for i, count in enumerate(_lengths(positions)):
        if count != n_joints:
            raise ValueError(f"trajectory point {i} has {count} positions for {n_joints} joints")
    bad = np.flatnonzero(times[:, 1] >= NS_PER_S)
    if bad.size:
        sec, nanosec = (int(v) for v in times[bad[0]])
        raise ValueError(f"duration must have 0 <= nanosec < 1e9, got sec={sec} nanosec={nanosec}")
    if stamp[0] < 0 or stamp[1] >= NS_PER_S:
        raise ValueError(f"time must have sec >= 0 and 0 <= nanosec < 1e9, got sec={stamp[0]} nanosec={stamp[1]}")
    shape = (len(times), n_joints)
    pos = _checks.float_array(_rows(positions, shape), "trajectory positions", shape)
    vel = _optional_matrix(velocities, "velocities", shape)
    acc = _optional_matrix(accelerations, "accelerations", shape)
    times_ns = times[:, 0] * NS_PER_S + times[:, 1]
    times_ns.setflags(write=False)

    def columns(m: JointMatrix | None) -> JointMatrix | None:
        if m is None:
            return None
        out = m[:, order]
        out.setflags(write=False)
        return out

    return JointTrajectoryData(
        joint_names=tuple(names[i] for i in order),
        times_ns=times_ns,
        positions=columns(pos),
        velocities=columns(vel),
        accelerations=columns(acc),
        stamp_ns=int(stamp[0]) * NS_PER_S + int(stamp[1]),
        frame_id=frame_id,
    )


def _lengths(rows) -> list[int]:
    """The number of values of each row (an (N, k) array's rows all hold k)."""
    if isinstance(rows, np.ndarray):
        return [rows.shape[1]] * rows.shape[0]
    return [len(r) for r in rows]
