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

import numpy as np

_HEADER = 4  # bytes of the CDR encapsulation header; alignment counts from its end
_ENDIAN = {b"\x00\x00": ">", b"\x00\x01": "<"}  # CDR_BE, CDR_LE


class _Cursor:
    """Reads uint32 counts and skips strings in CDR bytes (plain, not XCDR2)."""

    def __init__(self, data: bytes, what: str) -> None:
        if len(data) < _HEADER + 4 or bytes(data[:2]) not in _ENDIAN:
            raise ValueError(f"{what}: not a CDR message ({len(data)} bytes, header {bytes(data[:4])!r})")
        self.data, self.what, self.pos = memoryview(data), what, _HEADER
        self._u32 = struct.Struct(_ENDIAN[bytes(data[:2])] + "I")

    def align(self, size: int) -> None:
        """To the next multiple of ``size`` bytes counted from the end of the header."""
        self.pos = _HEADER + -(-(self.pos - _HEADER) // size) * size

    def u32(self) -> int:
        self.align(4)
        if self.pos + 4 > len(self.data):
            raise ValueError(f"{self.what}: truncated at byte {self.pos} of {len(self.data)}")
        (value,) = self._u32.unpack_from(self.data, self.pos)
        self.pos += 4
        return value

    def stamp(self) -> tuple[int, int]:
        """A builtin_interfaces/Time (int32 sec, uint32 nanosec) as (sec, nanosec)."""
        sec = self.u32()
        return (sec - (1 << 32) if sec >= 1 << 31 else sec), self.u32()

    def stamp_ns(self) -> int:
        """A builtin_interfaces/Time in ns."""
        sec, nanosec = self.stamp()
        return sec * 1_000_000_000 + nanosec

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



@dataclass(frozen=True, eq=False)
class RawTrajectory:
    """The fields of a serialized JointTrajectory read straight from its CDR bytes, not checked
    (:func:`snake_head_msgs_py.joint_trajectory.joint_trajectory_from_cdr` checks them as it
    checks a decoded message).

    Attributes:
        stamp: header stamp (sec, nanosec) as sent.
        frame_id: header frame_id.
        joint_names: the names, in message order.
        times: (N, 2) int64 time_from_start of each point (sec, nanosec) as sent.
        positions, velocities, accelerations: N float64 rows each, as an (N, k) array when
            every point holds k values, else a list of each point's own (k_i,) array.
    """

    stamp: tuple[int, int]
    frame_id: str
    joint_names: tuple[str, ...]
    times: np.ndarray
    positions: np.ndarray | list[np.ndarray]
    velocities: np.ndarray | list[np.ndarray]
    accelerations: np.ndarray | list[np.ndarray]


@dataclass(frozen=True)
class _Point:
    """Where one JointTrajectoryPoint's fields lie (byte offsets into the message)."""

    start: int
    counts: tuple[int, int, int, int]  # positions, velocities, accelerations, effort
    values: tuple[int, int, int, int]  # the first double of each sequence
    count_at: tuple[int, int, int, int]  # each sequence's uint32 count
    time_at: int  # time_from_start (int32 sec, uint32 nanosec)
    end: int


def _point(cursor: _Cursor) -> _Point:
    start = cursor.pos
    counts, values, count_at = [], [], []
    for _ in range(4):
        n = cursor.u32()
        count_at.append(cursor.pos - 4)
        if n:
            cursor.align(8)
        values.append(cursor.pos)
        cursor.skip(8 * n)
        counts.append(n)
    cursor.u32()
    time_at = cursor.pos - 4
    cursor.skip(4)
    return _Point(start, tuple(counts), tuple(values), tuple(count_at), time_at, cursor.pos)


def _alike_points(u32: np.ndarray, f64: np.ndarray, head: list[_Point], n: int, size: int):
    """(times (n, 2), [positions, velocities, accelerations] (n, k) each) of the ``n`` points
    that start with ``head`` (two points of the same four counts) when every one of them is laid
    out as those two are, alternately, their counts checked at the predicted offsets; else None."""
    if len(head) < 2 or head[0].counts != head[1].counts or (head[1].end - head[0].start) % 8:
        return None
    pair = head[1].end - head[0].start  # bytes of two points: the layout repeats with them
    k = np.arange(n)
    odd = (k % 2).astype(bool)
    base = (k // 2) * pair

    def at(offset0: int, offset1: int) -> np.ndarray:
        return base + np.where(odd, offset1, offset0)

    if int(base[-1]) + (head[1].end if odd[-1] else head[0].end) > size:
        return None
    if not all(np.array_equal(u32[at(head[0].count_at[f], head[1].count_at[f]) // 4], np.full(n, head[0].counts[f]))
               for f in range(4)):
        return None
    t = at(head[0].time_at, head[1].time_at) // 4
    times = np.stack([_signed(u32[t].astype(np.int64)), u32[t + 1].astype(np.int64)], axis=1)
    fields = [f64[((at(head[0].values[f], head[1].values[f]) - _HEADER) // 8)[:, None] + np.arange(head[0].counts[f])]
              for f in range(3)]
    return times, fields


def _text(cursor: _Cursor) -> str:
    n = cursor.u32()
    at = cursor.pos
    cursor.skip(n)
    return bytes(cursor.data[at:at + n]).rstrip(b"\0").decode("utf-8", errors="replace")


def _signed(sec: np.ndarray) -> np.ndarray:
    return np.where(sec >= 1 << 31, sec - (1 << 32), sec)


def trajectory_arrays(data: bytes) -> RawTrajectory:
    """Read a serialized ``trajectory_msgs/JointTrajectory`` into arrays without building a message.

    Points laid out alike (the same four counts, as a sender's trajectory has) are read at
    once: two points give the layout of every even and every odd point (the first two, or the
    second and third when the first point's padding is its own, as with an empty effort field),
    and every point's four counts are compared at their predicted offsets before a value is read. Any
    other message is walked point by point. Raises ``ValueError`` for bytes that are not such a
    message (too short, a count running past the end).
    """
    cursor = _Cursor(data, "joint trajectory")
    endian = _ENDIAN[bytes(data[:2])]
    stamp = cursor.stamp()
    frame_id = _text(cursor)
    n_names = cursor.u32()
    if n_names > len(data) // 4:
        raise ValueError(f"joint trajectory: {n_names} joint names cannot fit in {len(data)} bytes")
    names = tuple(_text(cursor) for _ in range(n_names))
    n = cursor.u32()
    if n > (len(data) - cursor.pos) // 24:  # a point takes at least four counts and a time
        raise ValueError(f"joint trajectory: {n} points cannot fit in {len(data)} bytes")
    u32 = np.frombuffer(data, dtype=endian + "u4", count=len(data) // 4)
    f64 = np.frombuffer(data, dtype=endian + "f8", offset=_HEADER, count=(len(data) - _HEADER) // 8)
    head = [_point(cursor) for _ in range(min(n, 3))]
    # the layout repeats every two points from the first, or (the first point's padding its own)
    # from the second: one more point is walked then
    for first in (0, 1):
        alike = _alike_points(u32, f64, head[first:first + 2], n - first, len(data))
        if alike is not None:
            times, fields = alike
            if first:  # the first point, walked, ahead of the rest when it holds as many values
                time0, fields0 = _walked(u32, f64, head[:1])
                if any(f0[0].size != f.shape[1] for f0, f in zip(fields0, fields)):
                    break
                times = np.concatenate((time0, times))
                fields = [np.concatenate((f0[0][None], f)) for f0, f in zip(fields0, fields)]
            return RawTrajectory(stamp, frame_id, names, times, *fields)
    times, fields = _walked(u32, f64, head + [_point(cursor) for _ in range(n - len(head))])
    return RawTrajectory(stamp, frame_id, names, times, *fields)


def _walked(u32: np.ndarray, f64: np.ndarray, points: list[_Point]) -> tuple[np.ndarray, list[list[np.ndarray]]]:
    """(times (N, 2), [positions, velocities, accelerations], each N rows of their own length) of
    walked ``points``."""
    times = np.array([[u32[p.time_at // 4], u32[p.time_at // 4 + 1]] for p in points], dtype=np.int64)
    times = times.reshape(len(points), 2)
    times[:, 0] = _signed(times[:, 0])
    fields = [[f64[(p.values[f] - _HEADER) // 8:(p.values[f] - _HEADER) // 8 + p.counts[f]] for p in points]
              for f in range(3)]
    return times, fields
