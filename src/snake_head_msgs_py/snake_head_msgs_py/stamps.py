"""Time stamps as integer nanoseconds ↔ ``builtin_interfaces`` Time/Duration, Clock, Header.

Times are integer nanoseconds everywhere in snake_head (STYLE.md); these helpers are
the only place that splits them into ``sec`` / ``nanosec``.
"""

from __future__ import annotations

from builtin_interfaces.msg import Duration, Time
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Header

from . import _checks

NS_PER_S = 1_000_000_000
_INT32_MAX = 2**31 - 1
MAX_STAMP_NS = _INT32_MAX * NS_PER_S + NS_PER_S - 1
"""Largest time representable in ``builtin_interfaces/Time`` (int32 seconds), ns."""
MIN_DURATION_NS = -(2**31) * NS_PER_S
MAX_DURATION_NS = MAX_STAMP_NS


def time_from_ns(ns: int) -> Time:
    """Return the ``Time`` of ``ns`` nanoseconds since the clock's epoch (0 ≤ ns ≤ MAX_STAMP_NS)."""
    value = _checks.integer(ns, "stamp_ns", 0, MAX_STAMP_NS)
    sec, nanosec = divmod(value, NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def ns_from_time(t: Time) -> int:
    """Return ``t`` as integer nanoseconds; refuses negative seconds and nanosec ≥ 1e9."""
    if t.sec < 0 or t.nanosec >= NS_PER_S:
        raise ValueError(f"time must have sec >= 0 and 0 <= nanosec < 1e9, got sec={t.sec} nanosec={t.nanosec}")
    return t.sec * NS_PER_S + t.nanosec


def duration_from_ns(ns: int) -> Duration:
    """Return the ``Duration`` of ``ns`` nanoseconds (may be negative; nanosec is always in [0, 1e9))."""
    value = _checks.integer(ns, "duration_ns", MIN_DURATION_NS, MAX_DURATION_NS)
    sec, nanosec = divmod(value, NS_PER_S)
    return Duration(sec=sec, nanosec=nanosec)


def ns_from_duration(d: Duration) -> int:
    """Return ``d`` as integer nanoseconds; refuses nanosec ≥ 1e9."""
    if d.nanosec >= NS_PER_S:
        raise ValueError(f"duration must have 0 <= nanosec < 1e9, got sec={d.sec} nanosec={d.nanosec}")
    return d.sec * NS_PER_S + d.nanosec


def clock_msg(stamp_ns: int) -> Clock:
    """Return the ``/clock`` message for simulation time ``stamp_ns`` (ns)."""
    return Clock(clock=time_from_ns(stamp_ns))


def make_header(stamp_ns: int, frame_id: str) -> Header:
    """Return a ``Header`` stamped ``stamp_ns`` (ns) in ``frame_id``."""
    if not isinstance(frame_id, str):
        raise ValueError(f"frame_id must be a string, got {_checks.short_repr(frame_id)}")
    return Header(stamp=time_from_ns(stamp_ns), frame_id=frame_id)
