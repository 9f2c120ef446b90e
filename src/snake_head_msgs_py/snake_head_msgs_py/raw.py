"""Sizes of serialized messages, read before they are decoded: the caps of a receiver.

rclpy turns a message into Python objects before a callback sees it, and that costs by the
element: a 100,000-point ``JointTrajectory`` takes 1.3 s to deserialize (and 0.8 s more to
decode), a ``MarkerArray`` of 100,000 spheres 9.6 s. A node that must not stall subscribes
with ``raw=True`` and asks these functions first: they read the element counts from the CDR
bytes (the 4-byte encapsulation header, then the fields in order, each aligned to its size
counted from the end of that header) without building any message, so that a message over a
cap is refused at the cost of a few integer reads, whatever its size.

Every function raises ``ValueError`` for bytes that are not such a message (too short, an
unknown encapsulation, a count running past the end).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

_HEADER = 4  # bytes of the CDR encapsulation header; alignment counts from its end
_ENDIAN = {b"\x00\x00": ">", b"\x00\x01": "<"}  # CDR_BE, CDR_LE


class _Cursor:
    """Reads uint32 counts and skips strings in CDR bytes (plain, not XCDR2)."""

    def __init__(self, data: bytes, what: str) -> None:
        if len(data) < _HEADER + 4 or bytes(data[:2]) not in _ENDIAN:
            raise ValueError(f"{what}: not a CDR message ({len(data)} bytes, header {bytes(data[:4])!r})")
        self.data, self.what, self.pos = memoryview(data), what, _HEADER
        self._u32 = struct.Struct(_ENDIAN[bytes(data[:2])] + "I")

    def u32(self) -> int:
        self.pos = _HEADER + -(-(self.pos - _HEADER) // 4) * 4
        if self.pos + 4 > len(self.data):
            raise ValueError(f"{self.what}: truncated at byte {self.pos} of {len(self.data)}")
        (value,) = self._u32.unpack_from(self.data, self.pos)
        self.pos += 4
        return value

    def stamp_ns(self) -> int:
        """A builtin_interfaces/Time (int32 sec, uint32 nanosec) in ns."""
        sec = self.u32()
        return (sec - (1 << 32) if sec >= 1 << 31 else sec) * 1_000_000_000 + self.u32()

    def skip(self, n: int) -> None:
        if self.pos + n > len(self.data):
            raise ValueError(f"{self.what}: a field of {n} bytes at byte {self.pos} runs past the end "
                             f"({len(self.data)} bytes)")
        self.pos += n

    def string(self) -> None:
        self.skip(self.u32())


@dataclass(frozen=True)
class TrajectorySize:
    """What a serialized ``trajectory_msgs/JointTrajectory`` holds: joints named, points, bytes,
    and its header stamp (ns), which names it in the receiver's answer."""

    joints: int
    points: int
    size: int
    stamp_ns: int


def trajectory_size(data: bytes, max_joints: int) -> TrajectorySize:
    """The counts of a serialized JointTrajectory (header, joint names, points), read from its
    bytes; the joint names are skipped only when there are at most ``max_joints`` (else
    ``joints`` is their count and ``points`` -1: the message is refused on that already)."""
    cursor = _Cursor(data, "joint trajectory")
    stamp = cursor.stamp_ns()
    cursor.string()  # header.frame_id
    joints = cursor.u32()
    if joints > max_joints:
        return TrajectorySize(joints, -1, len(data), stamp)
    for _ in range(joints):
        cursor.string()
    return TrajectorySize(joints, cursor.u32(), len(data), stamp)


def trajectory_max_bytes(max_points: int, joints: int) -> int:
    """The most bytes a JointTrajectory of ``max_points`` points of ``joints`` joints takes:
    positions, velocities, accelerations and efforts of every joint in every point (each a count,
    its alignment and 8 bytes a value), its time, and 64 KiB for the header and the names."""
    per_point = 4 * (8 + 8 * joints) + 8
    return max_points * per_point + 65536


def marker_count(data: bytes) -> int:
    """The number of markers of a serialized ``visualization_msgs/MarkerArray``."""
    return _Cursor(data, "marker array").u32()


def trajectory_fault(data: bytes, max_points: int, joints: int) -> str:
    """Why a serialized JointTrajectory may not be decoded by a robot of ``joints`` joints that
    takes at most ``max_points`` points ("" when it may): more joints than the robot has, more
    points than the cap, more bytes than such a trajectory takes (:func:`trajectory_max_bytes`),
    or bytes that are not a trajectory."""
    try:
        size = trajectory_size(data, joints)
    except ValueError as exc:
        return str(exc)
    if size.joints > joints:
        return f"trajectory names {size.joints} joints, the robot has {joints}"
    if size.points > max_points:
        return (f"trajectory has {size.points} points, more than max_trajectory_points = {max_points} "
                f"(refused before decoding)")
    limit = trajectory_max_bytes(max_points, joints)
    if size.size > limit:
        return (f"trajectory message of {size.size} bytes exceeds the {limit} bytes {max_points} points of "
                f"{joints} joints take (refused before decoding)")
    return ""


def marker_array_max_markers(max_obstacles: int) -> int:
    """The most markers an obstacle set of ``max_obstacles`` spheres needs in one array: a
    DELETEALL, a DELETE for each sphere of the previous set and an ADD for each of the new."""
    return 2 * max_obstacles + 1


def marker_array_fault(data: bytes, max_obstacles: int) -> str:
    """Why a serialized MarkerArray of obstacles may not be decoded ("" when it may): more markers
    than a set of ``max_obstacles`` needs (:func:`marker_array_max_markers`), or bytes that are
    not a marker array."""
    try:
        n = marker_count(data)
    except ValueError as exc:
        return str(exc)
    most = marker_array_max_markers(max_obstacles)
    if n > most:
        return (f"{n} obstacle markers exceed the {most} a set of max_obstacles = {max_obstacles} needs "
                f"(refused before decoding)")
    return ""
